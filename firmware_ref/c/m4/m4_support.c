/*
 * m4_support.c - the harness's standard streams and clock on the MPS2 AN386 board
 * (Cortex-M4) under QEMU, over ARM semihosting (docs/pil.md).
 *
 * stdin, stdout and stderr are the host's /dev/stdin, /dev/stdout and /dev/stderr,
 * opened with SYS_OPEN and read and written with SYS_READ and SYS_WRITE: QEMU
 * (`-semihosting-config enable=on,target=native`) opens them in its own process, so
 * the harness's line protocol flows through QEMU's standard input and output. The
 * semihosting console (SYS_READC, what picolibc's own stdin uses) cannot be used: in
 * QEMU 7.2 it returns 0 at once instead of blocking for input from a pipe.
 *
 * Input is read in chunks (one SYS_READ returns what the pipe holds, at least one
 * byte, and blocks only when it holds nothing), output is written a line at a time,
 * so a harness answers each line without waiting for more input (docs/vectors.md).
 * The exit status reaches QEMU's through picolibc's exit(): SYS_EXIT_EXTENDED.
 * fgets is the C standard's (see __wrap_fgets), as on the host.
 */
#include <semihost.h>
#include <stdio.h>
#include <sys/time.h>

#include "m4_port.h"

#define STREAM_BUFFER_BYTES 512

typedef struct {
    const char *path; /* the host file */
    int mode;         /* SH_OPEN_R; SH_OPEN_A: appends, truncates nothing QEMU's caller wrote */
    int handle;       /* semihosting handle, -1 until opened */
    char buffer[STREAM_BUFFER_BYTES];
    size_t used;      /* input: bytes in buffer; output: bytes waiting */
    size_t next;      /* input: the next byte to return */
} host_stream_t;

static host_stream_t host_in = {"/dev/stdin", SH_OPEN_R, -1, {0}, 0, 0};
static host_stream_t host_out = {"/dev/stdout", SH_OPEN_A, -1, {0}, 0, 0};
static host_stream_t host_err = {"/dev/stderr", SH_OPEN_A, -1, {0}, 0, 0};

static int opened(host_stream_t *stream)
{
    if (stream->handle < 0) {
        stream->handle = sys_semihost_open(stream->path, stream->mode);
    }
    return stream->handle >= 0;
}

/* SYS_READ returns the number of bytes NOT read: none read is the end of input. */
static int host_getc(host_stream_t *stream)
{
    if (stream->next == stream->used) {
        if (!opened(stream)) {
            return _FDEV_ERR;
        }
        const uintptr_t unread = sys_semihost_read(stream->handle, stream->buffer, sizeof stream->buffer);
        stream->next = 0;
        if (unread >= sizeof stream->buffer) { /* nothing read: the end, or (all ones) an error */
            stream->used = 0;
            return unread == sizeof stream->buffer ? _FDEV_EOF : _FDEV_ERR;
        }
        stream->used = sizeof stream->buffer - (size_t)unread;
    }
    return (unsigned char)stream->buffer[stream->next++];
}

static int host_flush(host_stream_t *stream)
{
    size_t unwritten;
    if (stream->used == 0) {
        return 0;
    }
    if (!opened(stream)) {
        return _FDEV_ERR;
    }
    unwritten = (size_t)sys_semihost_write(stream->handle, stream->buffer, stream->used);
    stream->used = 0;
    return unwritten == 0 ? 0 : _FDEV_ERR;
}

static int host_putc(host_stream_t *stream, char c)
{
    stream->buffer[stream->used++] = c;
    if (c == '\n' || stream->used == sizeof stream->buffer) {
        return host_flush(stream) == 0 ? (unsigned char)c : _FDEV_ERR;
    }
    return (unsigned char)c;
}

static int in_get(FILE *file) { (void)file; return host_getc(&host_in); }
static int out_put(char c, FILE *file) { (void)file; return host_putc(&host_out, c); }
static int out_flush(FILE *file) { (void)file; return host_flush(&host_out); }
static int err_put(char c, FILE *file) { (void)file; return host_putc(&host_err, c); }
static int err_flush(FILE *file) { (void)file; return host_flush(&host_err); }

static FILE in_file = FDEV_SETUP_STREAM(NULL, in_get, NULL, _FDEV_SETUP_READ);
static FILE out_file = FDEV_SETUP_STREAM(out_put, NULL, out_flush, _FDEV_SETUP_WRITE);
static FILE err_file = FDEV_SETUP_STREAM(err_put, NULL, err_flush, _FDEV_SETUP_WRITE);

/* picolibc's streams (libsemihost's iob.c, over the console) are replaced by these. */
FILE *const stdin = &in_file;
FILE *const stdout = &out_file;
FILE *const stderr = &err_file;

/* A partial last line (no '\n') still reaches the host when the harness returns. */
static void __attribute__((destructor)) flush_streams(void)
{
    (void)host_flush(&host_out);
    (void)host_flush(&host_err);
}

/* picolibc's fgets returns NULL at the end of input even after reading characters, so a
 * last line without '\n' would be lost; the C standard (and the host's C library) return
 * it. Linked with -Wl,--wrap=fgets, the harness gets the standard behaviour. */
char *__wrap_fgets(char *line, int size, FILE *stream);
char *__wrap_fgets(char *line, int size, FILE *stream)
{
    int length = 0;
    if (size < 1) {
        return NULL;
    }
    while (length < size - 1) {
        const int c = getc(stream);
        if (c == EOF) {
            break;
        }
        line[length++] = (char)c;
        if (c == '\n') {
            break;
        }
    }
    if (length == 0 || ferror(stream)) {
        return NULL;
    }
    line[length] = '\0';
    return line;
}

/* The host's clock through semihosting (microseconds): the benchmark mode's timer. */
int clock_gettime(clockid_t clock_id, struct timespec *now)
{
    struct timeval host_now;
    (void)clock_id;
    if (gettimeofday(&host_now, NULL) != 0) {
        return -1;
    }
    now->tv_sec = host_now.tv_sec;
    now->tv_nsec = (long)host_now.tv_usec * 1000L;
    return 0;
}
