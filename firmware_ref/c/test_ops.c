/*
 * test_ops.c - vector runner for fxp_ops.h, driven by tests/fixed/test_ops_c_twin.py.
 *
 * Reads one operation a line from stdin: `<op> <int> <int> ...`, op named as in the
 * Python reference (firmware_ref/fixed/ops.py), arguments in its order without `st`;
 * interp_table, whose table is an array, takes `x origin shift n t0 ... t(n-1)`
 * (2 <= n <= MAX_TABLE). Writes one line a line read:
 * `<result...> <saturations> <div_by_zero> <acc_overflow>`, the counter being the
 * running one (it persists across lines; `set_counter s d a` sets it). Output is
 * flushed after every line, so a caller can use it interactively.
 * A malformed line, an unknown op, or arguments outside the header's preconditions
 * end the run with a message on stderr and exit status 2.
 *
 * Each op's argument kinds (op_t.kinds) are checked before it runs; the ops that only
 * call their operator are one X-macro list (SIMPLE_OPS).
 *
 * Build: gcc -std=c99 -Wall -Wextra -Werror -pedantic -O2 test_ops.c -o test_ops
 */
#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fxp_ops.h"

#define MAX_TABLE 32
#define MAX_ARGS (4 + MAX_TABLE)

/* Argument kinds, one letter an argument (the op's preconditions on each): l int64,
 * i int32, b bits 1..32, s shift 0..63, f fraction length 0..30, n breakpoints
 * 2..INT32_MAX, u uint32. */
typedef struct {
    const char *name;
    const char *kinds;
    int variadic; /* interp_table: after its kinds, n = arg[3] then n int32 table entries */
    /* Checks the preconditions beyond the kinds, writes the results, returns how many
     * (-1: bad args). */
    int (*run)(fxp_counter_t *st, const int64_t *a, int64_t *out);
} op_t;

static int in_range(int64_t value, int64_t lo, int64_t hi)
{
    return lo <= value && value <= hi;
}

/* Whether every argument fits its kind (one letter of kinds an argument). */
static int args_fit(const char *kinds, const int64_t *a)
{
    static const struct {
        char kind;
        int64_t lo, hi;
    } ranges[] = {{'l', INT64_MIN, INT64_MAX}, {'i', INT32_MIN, INT32_MAX}, {'b', 1, 32}, {'s', 0, 63},
                  {'f', 0, 30}, {'n', 2, INT32_MAX}, {'u', 0, UINT32_MAX}};
    size_t k, r;
    for (k = 0; kinds[k] != '\0'; ++k) {
        for (r = 0; ranges[r].kind != kinds[k]; ++r) {
            /* find the letter's range: every letter of the op table is in ranges */
        }
        if (!in_range(a[k], ranges[r].lo, ranges[r].hi)) {
            return 0;
        }
    }
    return 1;
}

#define I32(k) ((int32_t)a[k])
#define INT(k) ((int)a[k])

/* the ops whose preconditions are their arguments' kinds: X(name, kinds, call on a[]) */
#define SIMPLE_OPS(X) \
    X(sat, "lb", fxp_sat(st, a[0], INT(1))) \
    X(sat_unsigned, "lb", fxp_sat_unsigned(st, a[0], INT(1))) \
    X(shr_floor, "ls", fxp_shr_floor(a[0], INT(1))) \
    X(shr_round, "ls", fxp_shr_round(a[0], INT(1))) \
    X(shl_sat, "lsb", fxp_shl_sat(st, a[0], INT(1), INT(2))) \
    X(mul_requant, "iisb", fxp_mul_requant(st, I32(0), I32(1), INT(2), INT(3))) \
    X(mac, "lii", fxp_mac(st, a[0], I32(1), I32(2))) \
    X(add_sat, "iib", fxp_add_sat(st, I32(0), I32(1), INT(2))) \
    X(sub_sat, "iib", fxp_sub_sat(st, I32(0), I32(1), INT(2))) \
    X(neg_sat, "ib", fxp_neg_sat(st, I32(0), INT(1))) \
    X(abs_sat, "ib", fxp_abs_sat(st, I32(0), INT(1))) \
    X(div_trunc, "llb", fxp_div_trunc(st, a[0], a[1], INT(2))) \
    X(mac2, "liiii", fxp_mac2(st, a[0], I32(1), I32(2), I32(3), I32(4))) \
    X(mac3, "liiiiii", fxp_mac3(st, a[0], I32(1), I32(2), I32(3), I32(4), I32(5), I32(6))) \
    X(requant, "lsb", fxp_requant(st, a[0], INT(1), INT(2))) \
    X(dot2_requant, "iiiisb", fxp_dot2_requant(st, I32(0), I32(1), I32(2), I32(3), INT(4), INT(5))) \
    X(dot3_requant, "iiiiiisb", fxp_dot3_requant(st, I32(0), I32(1), I32(2), I32(3), I32(4), I32(5), INT(6), \
                                                 INT(7)))

#define DEFINE_RUN(name, kinds, call) \
    static int run_##name(fxp_counter_t *st, const int64_t *a, int64_t *out) \
    { \
        (void)st; \
        out[0] = (call); \
        return 1; \
    }
SIMPLE_OPS(DEFINE_RUN)
#undef DEFINE_RUN

static int run_clamp(fxp_counter_t *st, const int64_t *a, int64_t *out)
{
    (void)st;
    if (a[1] > a[2]) {
        return -1;
    }
    out[0] = fxp_clamp(a[0], a[1], a[2]);
    return 1;
}

static int run_interp(fxp_counter_t *st, const int64_t *a, int64_t *out)
{
    (void)st;
    if (!in_range(a[2], 0, INT64_C(1) << a[3])) {
        return -1;
    }
    out[0] = fxp_interp(I32(0), I32(1), I32(2), INT(3));
    return 1;
}

static int run_locate_breakpoint(fxp_counter_t *st, const int64_t *a, int64_t *out)
{
    fxp_breakpoint_t bp;
    (void)st;
    bp = fxp_locate_breakpoint(I32(0), INT(1), I32(2));
    out[0] = bp.index;
    out[1] = bp.frac;
    return 2;
}

static int run_interp2(fxp_counter_t *st, const int64_t *a, int64_t *out)
{
    (void)st;
    if (!in_range(a[4], 0, INT64_C(1) << a[5]) || !in_range(a[6], 0, INT64_C(1) << a[7])) {
        return -1;
    }
    out[0] = fxp_interp2(I32(0), I32(1), I32(2), I32(3), I32(4), INT(5), I32(6), INT(7));
    return 1;
}

/* x origin shift n t0 ... t(n-1); main has checked that n + 4 arguments were given */
static int run_interp_table(fxp_counter_t *st, const int64_t *a, int64_t *out)
{
    int32_t table[MAX_TABLE];
    int i;
    for (i = 0; i < (int)a[3]; ++i) {
        if (!in_range(a[4 + i], INT32_MIN, INT32_MAX)) {
            return -1;
        }
        table[i] = I32(4 + i);
    }
    out[0] = fxp_interp_table(st, table, I32(3), I32(0), I32(1), INT(2));
    return 1;
}

static int run_set_counter(fxp_counter_t *st, const int64_t *a, int64_t *out)
{
    (void)out;
    st->saturations = (uint32_t)a[0];
    st->div_by_zero = (uint32_t)a[1];
    st->acc_overflow = (uint32_t)a[2];
    return 0; /* no result, only the counter */
}

#define SIMPLE_ENTRY(name, kinds, call) {#name, kinds, 0, run_##name},
static const op_t OPS[] = {
    SIMPLE_OPS(SIMPLE_ENTRY)
    {"clamp", "lll", 0, run_clamp},
    {"interp", "iilf", 0, run_interp},
    {"locate_breakpoint", "ifn", 0, run_locate_breakpoint},
    {"interp2", "iiiilflf", 0, run_interp2},
    {"interp_table", "iif", 1, run_interp_table},
    {"set_counter", "uuu", 0, run_set_counter},
};
#undef SIMPLE_ENTRY

static const op_t *find_op(const char *name)
{
    size_t i;
    for (i = 0; i < sizeof OPS / sizeof OPS[0]; ++i) {
        if (strcmp(OPS[i].name, name) == 0) {
            return &OPS[i];
        }
    }
    return NULL;
}

static int fail(long line_no, const char *what, const char *line)
{
    fprintf(stderr, "test_ops: line %ld: %s: %s\n", line_no, what, line);
    return 2;
}

int main(void)
{
    char line[1024];
    char copy[1024];
    long line_no = 0;
    fxp_counter_t st = {0u, 0u, 0u};

    while (fgets(line, sizeof line, stdin) != NULL) {
        int64_t arg[MAX_ARGS];
        int64_t out[2];
        int n_args = 0;
        int n_out;
        int i;
        char *token;
        const op_t *op;

        ++line_no;
        line[strcspn(line, "\r\n")] = '\0';
        memcpy(copy, line, sizeof line);
        token = strtok(line, " \t");
        if (token == NULL) {
            return fail(line_no, "empty line", copy);
        }
        op = find_op(token);
        if (op == NULL) {
            return fail(line_no, "unknown op", copy);
        }
        while ((token = strtok(NULL, " \t")) != NULL) {
            char *end;
            if (n_args == MAX_ARGS) {
                return fail(line_no, "too many arguments", copy);
            }
            errno = 0;
            arg[n_args++] = (int64_t)strtoll(token, &end, 10);
            if (errno != 0 || *end != '\0') {
                return fail(line_no, "not an int64", copy);
            }
        }
        if (op->variadic ? n_args < 4 || !in_range(arg[3], 2, MAX_TABLE) || n_args != 4 + arg[3]
                         : n_args != (int)strlen(op->kinds)) {
            return fail(line_no, "wrong number of arguments", copy);
        }
        n_out = args_fit(op->kinds, arg) ? op->run(&st, arg, out) : -1;
        if (n_out < 0) {
            return fail(line_no, "arguments outside the preconditions", copy);
        }
        for (i = 0; i < n_out; ++i) {
            printf("%" PRId64 " ", out[i]);
        }
        printf("%" PRIu32 " %" PRIu32 " %" PRIu32 "\n", st.saturations, st.div_by_zero,
               st.acc_overflow);
        fflush(stdout);
    }
    return 0;
}
