/*
 * ladder_state_machine.c - the mode logic of the C twin, step 8 of a cycle: a
 * transcription of firmware_ref/fixed/state_machine.py (same order, same names with the
 * prefix ladder_). INIT -> STANDBY -> ACTIVE, FAULT; thresholds from ladder_tables.h.
 */
#include "ladder_cycle_private.h"

/* per fault bit (state_machine._LIMITS, the LADDER_SM_* bits in order): the range its
 * checked value must stay in */
static const int32_t fault_limits[][3] = {
    {0, STALE_LIMIT_CYCLES, LADDER_SM_LEVER_STALE}, {0, STALE_LIMIT_CYCLES, LADDER_SM_ANGLE_STALE},
    {0, STALE_LIMIT_CYCLES, LADDER_SM_STRAIN_STALE}, {0, STALE_LIMIT_CYCLES, LADDER_SM_GYRO_STALE},
    {0, STALE_LIMIT_CYCLES, LADDER_SM_LENGTH_LOAD_STALE},
    {LADDER_MIN_LEVER, LADDER_MAX_LEVER, LADDER_SM_LEVER_RANGE},
    {LADDER_MIN_ANGLE, LADDER_MAX_ANGLE, LADDER_SM_ANGLE_RANGE},
    {LADDER_MIN_STRAIN, LADDER_MAX_STRAIN, LADDER_SM_STRAIN_RANGE},
    {LADDER_MIN_GYRO, LADDER_MAX_GYRO, LADDER_SM_GYRO_RANGE},
    {LADDER_MIN_LENGTH, LADDER_MAX_LENGTH, LADDER_SM_LENGTH_RANGE},
    {LADDER_MIN_LOAD, LADDER_MAX_LOAD, LADDER_SM_LOAD_RANGE},
    {ANGLE_JUMP_MIN, LADDER_SM_ANGLE_JUMP_MDEG, LADDER_SM_ANGLE_JUMP},
    {LENGTH_JUMP_MIN, LADDER_SM_LENGTH_JUMP_MM, LADDER_SM_LENGTH_JUMP},
    {LOAD_JUMP_MIN, LADDER_SM_LOAD_JUMP_RAW, LADDER_SM_LOAD_JUMP},
};
#define N_FAULT_BITS ((int)(sizeof fault_limits / sizeof fault_limits[0]))
#if STALE_LIMIT_CYCLES < 0 || LADDER_MIN_LEVER > LADDER_MAX_LEVER || LADDER_MIN_ANGLE > LADDER_MAX_ANGLE \
    || LADDER_MIN_STRAIN > LADDER_MAX_STRAIN || LADDER_MIN_GYRO > LADDER_MAX_GYRO \
    || LADDER_MIN_LENGTH > LADDER_MAX_LENGTH || LADDER_MIN_LOAD > LADDER_MAX_LOAD \
    || LADDER_SM_ANGLE_JUMP_MDEG < 0 || LADDER_SM_LENGTH_JUMP_MM < 0 || LADDER_SM_LOAD_JUMP_RAW < 0
#error "a fault range of ladder_tables.h has low > high (ladder_fault_causes' unsigned range test needs low <= high)"
#endif

/* Fault bits of this cycle's latched inputs (stale, out of range, jumping): the bit of
 * each checked value outside its range (fault_limits). */
uint16_t ladder_fault_causes(fxp_counter_t *st, const ladder_state_t *s)
{
    const int32_t checked[N_FAULT_BITS] = {
        s->lever_stale, s->angle_stale, s->strain_stale, s->gyro_stale, s->length_load_stale,
        s->lever, s->angle, s->strain, s->gyro, s->length, s->load,
        fxp_sub_sat(st, s->angle, s->prev_angle, 32), fxp_sub_sat(st, s->length, s->prev_length, 32),
        fxp_sub_sat(st, s->load, s->prev_load, 32)};
    unsigned causes = 0u;
    int k;
    /* unrolled, the table's limits become immediates and `checked` lives in registers */
    LADDER_UNROLL(N_FAULT_BITS)
    for (k = 0; k < N_FAULT_BITS; ++k) {
        const int32_t low = fault_limits[k][0], high = fault_limits[k][1], bit = fault_limits[k][2];
        /* low <= value <= high as one unsigned comparison (low <= high): value - low wraps
         * modulo 2^32 past high - low exactly when value < low or value > high; no branch */
        const unsigned outside = (uint32_t)checked[k] - (uint32_t)low > (uint32_t)high - (uint32_t)low;
        causes |= (unsigned)bit & (0u - outside);
    }
    return (uint16_t)causes;
}

/* Transition of s->mode at the end of a cycle; sets fault_code, valid_cycles and the
 * pending restarts of the next cycle. */
void ladder_advance(ladder_state_t *s, uint16_t causes)
{
    if (causes) {
        s->valid_cycles = 0;
    } else if (s->valid_cycles < VALID_CAP) {
        ++s->valid_cycles;
    }
    if (s->mode == INIT) {
        if (causes) {
            s->pending = RESTART_ESTIMATORS;
        } else if (s->valid_cycles >= INIT_CYCLES) {
            s->mode = STANDBY;
        }
    } else if (s->mode == FAULT) {
        s->fault_code = (uint16_t)(s->fault_code | causes);
        if (causes) {
            s->pending = RESTART_ESTIMATORS;
        } else if (s->valid_cycles >= RECOVERY_CYCLES && !s->deadman && s->valve == 0) {
            s->mode = STANDBY;
            s->fault_code = 0;
        }
    } else if (causes) {
        s->mode = FAULT;
        s->fault_code = causes;
        s->pending = RESTART_ESTIMATORS;
    } else if (s->mode == STANDBY) {
        if (s->deadman) {
            s->mode = ACTIVE;
            s->pending = RESET_REFERENCE;
        }
    } else if (!s->deadman) {
        s->mode = STANDBY;
    }
}
