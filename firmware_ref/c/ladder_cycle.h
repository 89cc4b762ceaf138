/*
 * ladder_cycle.h - the fixed-point controller cycle in C99: the C twin of
 * firmware_ref/fixed/cycle.py and state_machine.py (docs/c_twin.md).
 *
 * Same names, same order, same state layout as the Python reference; only the
 * operators of fxp_ops.h; the integer tables of ladder_tables.h (generated from the
 * same data as firmware_ref/generated/fixed_schedule.py). No floats, no dynamic
 * memory, no I/O, no clock: one call of ladder_step per 10 ms control cycle.
 *
 * Units (qformats.py): raw bus integers in (lever 0.001, angle mdeg, strain 0.01
 * microstrain, gyro mdeg/s, length mm, load 0.1 kg); angles Q8 mdeg, rates Q15 mdeg/s,
 * accelerations Q12 mdeg/s^2, deflections Q26 m, commands Q28, valve Q15 (1 = full).
 */
#ifndef LADDER_CYCLE_H
#define LADDER_CYCLE_H

#include <stdint.h>

#include "fxp_ops.h"
#include "ladder_tables.h"

/* control laws (DBC Status_Mode) and observer variants (cycle.py) */
#define LADDER_LAW_OFF 0
#define LADDER_LAW_FEEDFORWARD 1
#define LADDER_LAW_FULL 2
#define LADDER_OBSERVER_MIMO 0
#define LADDER_OBSERVER_PAPER 1

/* the words of one band-filter chain's states (qformats.STATES band_a_states, band_b_states) */
#define LADDER_BAND_STATES 8

/* One cycle's raw bus integers and freshness flags (qformats.INPUTS). Values outside
 * the plausible ranges are allowed (the cycle flags them); each must fit its word. */
typedef struct {
    int16_t lever;              /* 0.001 full lever */
    uint8_t deadman;            /* 1 = pressed */
    int32_t angle;              /* int20, mdeg */
    int32_t strain;             /* int24, 0.01 microstrain */
    int16_t gyro;               /* mdeg/s */
    uint16_t length;            /* mm */
    uint16_t load;              /* 0.1 kg */
    uint8_t lever_fresh;        /* flags 0/1: a valid frame within its timeout */
    uint8_t angle_fresh;
    uint8_t strain_fresh;
    uint8_t gyro_fresh;
    uint8_t length_load_fresh;
} ladder_inputs_t;

/* One cycle's results (qformats.OUTPUTS); mode and fault_code after this cycle's
 * transition. */
typedef struct {
    int16_t valve;              /* Q15 valve command on the bus */
    uint8_t mode;               /* LADDER_SM_INIT, _STANDBY, _ACTIVE, _FAULT */
    uint16_t fault_code;        /* fault bits latched since FAULT was entered */
    uint16_t causes;            /* fault bits of this cycle */
    uint8_t schedule_clamped;   /* length or load outside the schedule grid */
    uint8_t saturated;          /* a saturation in this cycle */
    uint32_t saturations;       /* saturations since the start */
    uint32_t div_by_zero;       /* divisions by zero since the start */
    int32_t u_ff;               /* Q28 full valve */
    int32_t u_fb;               /* Q28 full valve */
    int32_t z1_ref;             /* Q8 mdeg */
    int32_t z2_ref;             /* Q15 mdeg/s */
    int32_t z3_ref;             /* Q12 mdeg/s^2 */
    int32_t z4_ref;             /* Q12 mdeg/s^3 */
    int32_t nu_ref;             /* Q12 mdeg/s^4 */
    uint8_t reference_at_rest;  /* every reference derivative exactly 0 */
    int32_t v0_hat;             /* Q26 m */
    int32_t v1_hat;             /* Q26 m */
    int32_t offset_hat;         /* Q26 m/s */
    int32_t strain_deflection;  /* Q26 m */
} ladder_outputs_t;

/* Everything the cycle keeps between calls: cycle.State, field by field
 * (formats: qformats.STATES; coef holds the sched_* entries in LADDER_COEF_ order). */
typedef struct {
    uint8_t law;
    uint8_t observer;
    uint8_t mode;
    uint16_t fault_code;
    uint8_t valid_cycles;
    uint8_t pending;            /* LADDER_SM_RESTART_ESTIMATORS | LADDER_SM_RESET_REFERENCE */
    int16_t lever;              /* latched inputs */
    uint8_t deadman;
    int32_t angle;
    int32_t strain;
    int16_t gyro;
    uint16_t length;
    uint16_t load;
    uint8_t lever_stale;        /* consecutive cycles without a fresh frame */
    uint8_t angle_stale;
    uint8_t strain_stale;
    uint8_t gyro_stale;
    uint8_t length_load_stale;
    int32_t prev_angle;         /* latched values of the previous cycle */
    uint16_t prev_length;
    uint16_t prev_load;
    int32_t sched_length;       /* length and load of the last schedule update, -1: none */
    int32_t sched_load;
    uint8_t schedule_clamped;
    int32_t coef[LADDER_N_COEF];
    int32_t phi_m;              /* actuator model, Q8 mdeg and Q15 mdeg/s */
    int32_t dphi_m;
    int32_t v0;                 /* observer, Q26 m and m/s */
    int32_t dv0;
    int32_t v1;
    int32_t dv1;
    int32_t offset;
    int16_t history[LADDER_RING_SIZE]; /* trajectory: velocity commands w */
    uint16_t head;
    uint16_t idle_cycles;
    int32_t jerk;               /* trajectory counts */
    int32_t accel;
    int32_t vel;
    int64_t pos;
    int32_t committed;
    int32_t committed_lo;
    int32_t committed_hi;
    int32_t anchor;             /* Q8 mdeg */
    int32_t ref_angle;          /* Q8 mdeg */
    int16_t valve;              /* Q15 */
    int32_t u_off;              /* Q15 */
    int32_t overtone_v1;        /* strain-gain estimate: the mode-1 model, uncorrected, Q26 m and m/s */
    int32_t overtone_dv1;
    uint8_t adapt_phase;        /* 0 after a restart, 1 holding (a stale sensor or FAULT), 2 running */
    int32_t adapt_strain;       /* strain_input of the last update, Q26 m */
    int32_t adapt_gyro;         /* gyro_input of the last update, Q26 m/s */
    int32_t adapt_gyro_first;   /* gyro_input of the first update, Q26 m/s */
    int32_t adapt_angle;        /* int20 mdeg: the latched angle of the last update */
    int32_t band_a_states[LADDER_BAND_STATES]; /* band filter chains' sections, s1 s2 each, Q26 m/s */
    int32_t band_b_states[LADDER_BAND_STATES];
    int32_t sum_ab;             /* Q20 (m/s)^2: sum(a b), sum(b b), forgotten */
    int32_t sum_bb;
    int32_t strain_gain;        /* Q30: g and 1/g */
    int32_t inv_strain_gain;
    int32_t reset_inv_w0_sq;    /* Q31 s^2: the scheduled 1/w0^2 of the last reset */
    fxp_counter_t counter;      /* saturations, div_by_zero (and acc_overflow: see below) */
} ladder_state_t;

/* The power-up state (mode INIT) for a law and an observer variant; returns 0, or -1
 * (state untouched) when either is unknown. */
int ladder_initial_state(ladder_state_t *s, int law, int observer);

/* One control cycle: updates *s in place and writes *out. counter.acc_overflow stays 0
 * on every input the Python reference accepts (it raises OverflowError instead). */
void ladder_step(ladder_state_t *s, const ladder_inputs_t *inputs, ladder_outputs_t *out);

/* The scheduled coefficients at raw length (mm) and load (0.1 kg) into coef
 * (LADDER_COEF_ order): bilinear interpolation of LADDER_NODES, clamped at the grid's
 * edges, then the products computed from them. */
void ladder_schedule_coefficients(fxp_counter_t *st, int32_t length, int32_t load, int observer,
                                  int32_t coef[LADDER_N_COEF]);

#endif /* LADDER_CYCLE_H */
