/*
 * ladder_cycle_private.h - what ladder_cycle.c and ladder_state_machine.c share, private
 * to the C twin (a firmware build includes ladder_cycle.h only): the constants of
 * firmware_ref/fixed/cycle.py and calibration.py under their Python names, and the
 * state machine's functions (state_machine.py; C: prefixed ladder_).
 *
 * Calibration: Python reads the table values from the state's Calibration at run time;
 * the C twin compiles in the one of ladder_tables.h (generated from the same tables
 * module, fixed_schedule.py): another calibration is another generated header.
 */
#ifndef LADDER_CYCLE_PRIVATE_H
#define LADDER_CYCLE_PRIVATE_H

#include "ladder_cycle.h"

/* --- constants: generated coefficients, and shift counts from the Q-format table --- */
#define LENGTH_ORIGIN LADDER_LENGTH_AXIS_ORIGIN
#define LENGTH_SHIFT LADDER_LENGTH_AXIS_SHIFT
#define LENGTH_POINTS LADDER_LENGTH_AXIS_POINTS
#define LOAD_ORIGIN LADDER_LOAD_AXIS_ORIGIN
#define LOAD_SHIFT LADDER_LOAD_AXIS_SHIFT
#define LOAD_POINTS LADDER_LOAD_AXIS_POINTS
#define ANGLE_ORIGIN LADDER_ANGLE_AXIS_ORIGIN
#define ANGLE_SHIFT LADDER_ANGLE_AXIS_SHIFT
#define ANGLE_POINTS LADDER_ANGLE_AXIS_POINTS
#define LENGTH_LAST (LENGTH_ORIGIN + ((LENGTH_POINTS - 1) << LENGTH_SHIFT))
#define LOAD_LAST (LOAD_ORIGIN + ((LOAD_POINTS - 1) << LOAD_SHIFT))
#define ANGLE_ORIGIN_Q8 (ANGLE_ORIGIN * (INT32_C(1) << LADDER_ANGLE_Q)) /* no left shift of a negative */
#define ANGLE_SHIFT_Q8 (ANGLE_SHIFT + LADDER_ANGLE_Q)
#define NODES LADDER_NODES
#define KA LADDER_KA
#define CRUISE LADDER_CRUISE
#define N_NODE LADDER_N_NODE
#define N_COEF LADDER_N_COEF
#define I_K3 LADDER_COEF_K3
#define I_INV_L_EFF LADDER_COEF_INV_L_EFF
#define I_FB_GAIN N_NODE

#define ANGLE_ONE (INT32_C(1) << LADDER_ANGLE_Q) /* raw mdeg -> Q8 */
#define GYRO_ONE (INT32_C(1) << LADDER_RATE_Q)  /* raw mdeg/s -> Q15 */
#define GAIN_PHI LADDER_GAIN_PHI
#define GAIN_DPHI LADDER_GAIN_DPHI
#define GAIN_Q LADDER_Q_GAIN_PHI
#define GAIN_ONE (INT32_C(1) << GAIN_Q)
#define DPHI_SHIFT (LADDER_Q_GAIN_DPHI + LADDER_ANGLE_Q - LADDER_RATE_Q) /* gain x angle error -> rate */
#define DPHI_ONE (INT32_C(1) << DPHI_SHIFT)
#define CRUISE_SHIFT LADDER_Q_CRUISE

/* trajectory generator: windows N1, N2, N3 cycles */
#define N1 LADDER_WINDOWS_N1
#define N2 LADDER_WINDOWS_N2
#define N3 LADDER_WINDOWS_N3
#define AT_REST_CYCLES (N1 + N2 + N3 + 1) /* idle commands until the reference is exactly at rest */
#define RING_SIZE LADDER_RING_SIZE
#define RING_MASK (RING_SIZE - 1u)
#define LEVER_FULL LADDER_LEVER_FULL
#define LEVER_FULL_NEG (-LADDER_LEVER_FULL)
#define VEL_SCALE LADDER_VEL_SCALE
#define ACC_SCALE LADDER_ACC_SCALE
#define JERK_SCALE LADDER_JERK_SCALE
#define SNAP_SCALE LADDER_SNAP_SCALE
#define Z2_SHIFT (LADDER_Q_VEL_SCALE - LADDER_RATE_Q)
#define Z3_SHIFT (LADDER_Q_ACC_SCALE - LADDER_ACCEL_Q)
#define Z3_MID_SHIFT (Z3_SHIFT + 2) /* (4 A + 4 J + D) / 4 */
#define Z4_SHIFT (LADDER_Q_JERK_SCALE - LADDER_ACCEL_Q)
#define NU_SHIFT (LADDER_Q_SNAP_SCALE - LADDER_ACCEL_Q)
#define POS_DIVISOR LADDER_POS_DIVISOR
#define STEPS_PER_ANGLE LADDER_STEPS_PER_ANGLE
#define STEPS_SHIFT LADDER_Q_STEPS_PER_ANGLE
#define WINDOW_LO (LADDER_ANGLE_WINDOW[0])
#define WINDOW_HI (LADDER_ANGLE_WINDOW[1])

/* feedforward (one MAC chain over the reference counts) and the k_A lookup angle */
#define FF_VEL LADDER_FF_VEL
#define FF_ACC LADDER_FF_ACC
#define FF_JERK LADDER_FF_JERK
#define FF_SNAP LADDER_FF_SNAP
#define FF_JERK_SNAP LADDER_FF_JERK_SNAP
#define FF_MID_JERK_SHIFT (LADDER_Q_FF_JERK_SNAP - LADDER_ACCEL_Q)
#define FF_SHIFT (LADDER_Q_FF_VEL - LADDER_RATE_Q)
#define FF_DAMPING_ACC LADDER_FF_DAMPING_ACC
#define FF_DAMPING_JERK LADDER_FF_DAMPING_JERK
#define FF_DAMPING_SNAP LADDER_FF_DAMPING_SNAP
#define FF_DAMPING_SHIFT (LADDER_Q_FF_DAMPING_ACC - LADDER_ACCEL_Q)
#define HALF_TS LADDER_HALF_TS
#define PHI_REF_SHIFT (LADDER_Q_INV_W0_SQ + LADDER_ACCEL_Q - LADDER_ANGLE_Q)
#define KA_Q LADDER_Q_KA
#define RATE_TO_COMMAND (INT32_C(1) << (LADDER_COMMAND_Q + KA_Q - LADDER_RATE_Q)) /* rate / k_A -> Q28 */
#define RATE_TO_VALVE (INT32_C(1) << (LADDER_VALVE_Q + KA_Q - LADDER_RATE_Q))     /* rate / k_A -> Q15 */
#define COMMAND_TO_VALVE (LADDER_COMMAND_Q - LADDER_VALVE_Q)

/* feedback */
#define V0_REF_SHIFT (LADDER_Q_KAPPA0 + LADDER_ACCEL_Q - LADDER_DEFLECTION_Q)
#define FB_SHIFT (LADDER_Q_FB_GAIN + LADDER_DEFLECTION_Q - LADDER_RATE_Q)
#define TAU_MDEG LADDER_TAU_MDEG
#define K3_L_SHIFT (LADDER_Q_K3 + LADDER_Q_INV_L_EFF - LADDER_Q_K3_INV_L_EFF)
#define FB_GAIN_SHIFT (LADDER_Q_K3_INV_L_EFF + LADDER_Q_TAU_MDEG - LADDER_Q_FB_GAIN)

/* output stage */
#define MAX_RATE LADDER_MAX_RATE
#define MAX_RATE_NEG (-LADDER_MAX_RATE)
#define LIMIT_NUMERATOR LADDER_LIMIT_NUMERATOR
#define VALVE_MAX ((INT32_C(1) << LADDER_VALVE_Q) - 1) /* |u| <= 1 - 2^-15 */
#define VALVE_MIN (1 - (INT32_C(1) << LADDER_VALVE_Q))
#define OFF_RATE_PER_STEP LADDER_OFF_RATE_PER_STEP
#define OFF_RAMP LADDER_OFF_RAMP
#define OFF_RAMP_NEG (-LADDER_OFF_RAMP)
#define SLEW_ACTIVE_NEG (-LADDER_SM_SLEW_ACTIVE)
#define STOP_RAMP_NEG (-LADDER_SM_STOP_RAMP)

/* estimators' time update */
#define RATE_COMMAND_SHIFT (KA_Q + LADDER_VALVE_Q - LADDER_RATE_Q)
#define ACCEL_PER_RATE LADDER_ACCEL_PER_RATE
#define ACCEL_SHIFT (LADDER_Q_ACCEL_PER_RATE + LADDER_RATE_Q - LADDER_ACCEL_Q)
#define ONE_MINUS_DECAY LADDER_ONE_MINUS_DECAY
#define DECAY_Q LADDER_Q_ONE_MINUS_DECAY
#define DECAY_ONE (INT32_C(1) << DECAY_Q)
#define COUPLING LADDER_COUPLING
#define TS_MINUS_COUPLING LADDER_TS_MINUS_COUPLING
#define PHI_STEP_SHIFT (LADDER_Q_COUPLING + LADDER_RATE_Q - LADDER_ANGLE_Q)

/* observer: residual chains and correction rows (x * 2^q + m0 r1 + m1 r2), prediction rows */
#define SD_SHIFT (LADDER_Q_STRAIN_TO_DEFLECTION - LADDER_DEFLECTION_Q)
#define C_SIGMA_Q LADDER_Q_C_SIGMA
#define C_PSI_Q LADDER_Q_C_PSI
#define C_SIGMA_ONE (INT32_C(1) << C_SIGMA_Q)
#define C_PSI_ONE (INT32_C(1) << C_PSI_Q)
#define GYRO_RATE_SHIFT (LADDER_Q_GYRO_TO_RATE + LADDER_RATE_Q - LADDER_DEFLECTION_Q)
#define M0_Q LADDER_Q_M00
#define M1_Q LADDER_Q_M10
#define M2_Q LADDER_Q_M20
#define M3_Q LADDER_Q_M30
#define M4_Q LADDER_Q_M40
#define M0_ONE (INT32_C(1) << M0_Q)
#define M1_ONE (INT32_C(1) << M1_Q)
#define M2_ONE (INT32_C(1) << M2_Q)
#define M3_ONE (INT32_C(1) << M3_Q)
#define M4_ONE (INT32_C(1) << M4_Q)
#define AD0_Q LADDER_Q_AD00
#define AD1_Q LADDER_Q_AD10
#define AD2_Q LADDER_Q_AD22
#define AD3_Q LADDER_Q_AD32
#define AD0_ONE (INT32_C(1) << AD0_Q)
#define AD2_ONE (INT32_C(1) << AD2_Q)

/* strain-gain estimate (firmware_ref/design/adaptation.py): phases, band filter, sums */
#define ADAPT_RESTARTED 0
#define ADAPT_HOLDING 1
#define ADAPT_RUNNING 2
#define I_BAND LADDER_COEF_BAND_NOTCH_B0
#define N_BAND 12
#define BAND_CHAIN_LENGTH 4 /* BAND_CHAIN (ladder_cycle.c): the notch, the high-pass, the low-pass twice */
#define BAND_STATES LADDER_BAND_STATES
#define BAND_Q LADDER_Q_BAND_NOTCH_B0
#define BAND_ONE (INT32_C(1) << BAND_Q)
#define STRAIN_GAIN_Q LADDER_Q_STRAIN_GAIN
#define STRAIN_GAIN_ONE (INT32_C(1) << STRAIN_GAIN_Q)
#define GYRO_INPUT_SHIFT (LADDER_Q_GYRO_TO_RATE - LADDER_DEFLECTION_Q) /* raw mdeg/s -> Q26 m/s */
#define PRODUCT_SHIFT (2 * LADDER_DEFLECTION_Q - LADDER_Q_SUM_AB)
#define FORGETTING_Q LADDER_Q_ADAPT_FORGETTING
#define STRAIN_GAIN_SQ (INT64_C(1) << (2 * STRAIN_GAIN_Q)) /* 1 in Q60: its quotient by g is 1/g in Q30 */
#define RESET_FRACTION LADDER_ADAPT_RESET_FRACTION /* a reset when it times |1/w0^2 - the last reset's| > the last reset's */
#define CYCLES_PER_S LADDER_CYCLES_PER_S
#define ADAPT_FORGETTING LADDER_ADAPT_FORGETTING
#define ADAPT_PRIOR LADDER_ADAPT_PRIOR
#define ADAPT_THRESHOLD LADDER_ADAPT_THRESHOLD
#define STRAIN_GAIN_MIN (LADDER_STRAIN_GAIN_RANGE[0])
#define STRAIN_GAIN_MAX (LADDER_STRAIN_GAIN_RANGE[1])

#if LADDER_Q_M00 != LADDER_Q_M01 || LADDER_Q_M10 != LADDER_Q_M11 || LADDER_Q_M20 != LADDER_Q_M21 \
    || LADDER_Q_M30 != LADDER_Q_M31 || LADDER_Q_M40 != LADDER_Q_M41 \
    || LADDER_Q_AD00 != LADDER_Q_AD01 || LADDER_Q_AD00 != LADDER_Q_BD0 + LADDER_ACCEL_Q - LADDER_DEFLECTION_Q \
    || LADDER_Q_AD10 != LADDER_Q_AD11 || LADDER_Q_AD10 != LADDER_Q_BD1 + LADDER_ACCEL_Q - LADDER_DEFLECTION_Q \
    || LADDER_Q_AD22 != LADDER_Q_AD23 || LADDER_Q_AD22 != LADDER_Q_BD2 + LADDER_ACCEL_Q - LADDER_DEFLECTION_Q \
    || LADDER_Q_AD32 != LADDER_Q_AD33 || LADDER_Q_AD32 != LADDER_Q_BD3 + LADDER_ACCEL_Q - LADDER_DEFLECTION_Q \
    || LADDER_Q_FF_ACC != LADDER_Q_FF_VEL || LADDER_Q_FF_JERK != LADDER_Q_FF_VEL \
    || LADDER_Q_FF_SNAP != LADDER_Q_FF_VEL || LADDER_Q_INV_W0_SQ + LADDER_ACCEL_Q != LADDER_Q_FF_VEL \
    || LADDER_Q_FF_DAMPING + LADDER_ACCEL_Q != LADDER_Q_FF_VEL \
    || LADDER_Q_FF_DAMPING_ACC != LADDER_Q_FF_DAMPING_JERK || LADDER_Q_FF_DAMPING_ACC != LADDER_Q_FF_DAMPING_SNAP \
    || LADDER_Q_JERK_SCALE != LADDER_Q_FF_JERK_SNAP \
    || LADDER_Q_HALF_TS + LADDER_RATE_Q != LADDER_Q_INV_W0_SQ + LADDER_ACCEL_Q \
    || LADDER_Q_TS_MINUS_COUPLING != LADDER_Q_COUPLING \
    || LADDER_Q_LIMIT_NUMERATOR - KA_Q != LADDER_VALVE_Q || LADDER_Q_MAX_RATE != LADDER_RATE_Q \
    || LADDER_Q_CRUISE != LADDER_Q_CRUISE_FRACTION \
    || AT_REST_CYCLES > RING_SIZE || (RING_SIZE & (RING_SIZE - 1)) != 0 || RING_SIZE > 65536 \
    || LADDER_LEVER_FULL * LADDER_OFF_RATE_PER_STEP > INT32_MAX \
    || LADDER_COEF_BAND_LOW_P2 != I_BAND + N_BAND - 1 || LADDER_COEF_C_SIGMA != I_BAND + N_BAND \
    || LADDER_Q_BAND_NOTCH_B1 != BAND_Q || LADDER_Q_BAND_NOTCH_P1 != BAND_Q || LADDER_Q_BAND_NOTCH_P2 != BAND_Q \
    || LADDER_Q_BAND_HIGH_B0 != BAND_Q || LADDER_Q_BAND_HIGH_B1 != BAND_Q || LADDER_Q_BAND_HIGH_P1 != BAND_Q \
    || LADDER_Q_BAND_HIGH_P2 != BAND_Q || LADDER_Q_BAND_LOW_B0 != BAND_Q || LADDER_Q_BAND_LOW_B1 != BAND_Q \
    || LADDER_Q_BAND_LOW_P1 != BAND_Q || LADDER_Q_BAND_LOW_P2 != BAND_Q \
    || 2 * BAND_CHAIN_LENGTH != BAND_STATES \
    || LADDER_Q_SUM_AB != LADDER_Q_SUM_BB || LADDER_Q_SUM_AB != LADDER_Q_ADAPT_PRIOR \
    || LADDER_Q_SUM_AB != LADDER_Q_ADAPT_THRESHOLD \
    || LADDER_Q_STRAIN_GAIN != LADDER_Q_STRAIN_GAIN_RANGE || LADDER_Q_STRAIN_GAIN != LADDER_Q_INV_STRAIN_GAIN
#error "the Q formats and constants of ladder_tables.h do not fit the cycle's MAC chains (conditions above)"
#endif

/* LADDER_UNROLL(n) before a loop: unroll it n times (gcc >= 8 and clang; nothing elsewhere, and
 * nothing at -Os: the unrolled schedule is 4.5 KB more Cortex-M4 code). A speed hint only: the
 * loop computes the same either way. */
#if (defined(__clang__) || (defined(__GNUC__) && __GNUC__ >= 8)) && !defined(__OPTIMIZE_SIZE__)
#define LADDER_PRAGMA_(text) _Pragma(#text)
#define LADDER_UNROLL(n) LADDER_PRAGMA_(GCC unroll n)
#else
#define LADDER_UNROLL(n)
#endif

/* --- state machine (state_machine.py) ---------------------------------------------- */
#define INIT LADDER_SM_INIT
#define STANDBY LADDER_SM_STANDBY
#define ACTIVE LADDER_SM_ACTIVE
#define FAULT LADDER_SM_FAULT
#define STALE_LIMIT_CYCLES LADDER_SM_STALE_LIMIT_CYCLES
#define STALE_CAP LADDER_SM_STALE_CAP
#define INIT_CYCLES LADDER_SM_INIT_CYCLES
#define RECOVERY_CYCLES LADDER_SM_RECOVERY_CYCLES
#define RESTART_ESTIMATORS LADDER_SM_RESTART_ESTIMATORS
#define RESET_REFERENCE LADDER_SM_RESET_REFERENCE
#define VALID_CAP (RECOVERY_CYCLES > INIT_CYCLES ? RECOVERY_CYCLES : INIT_CYCLES)
#define ANGLE_JUMP_MIN (-LADDER_SM_ANGLE_JUMP_MDEG)
#define LENGTH_JUMP_MIN (-LADDER_SM_LENGTH_JUMP_MM)
#define LOAD_JUMP_MIN (-LADDER_SM_LOAD_JUMP_RAW)

/* Fault bits of this cycle's latched inputs (state_machine.fault_causes). */
uint16_t ladder_fault_causes(fxp_counter_t *st, const ladder_state_t *s);

/* Transition of s->mode at the end of a cycle (state_machine.advance). */
void ladder_advance(ladder_state_t *s, uint16_t causes);

#endif /* LADDER_CYCLE_PRIVATE_H */
