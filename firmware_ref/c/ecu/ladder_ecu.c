/*
 * ladder_ecu.c - the portable C ECU node (ladder_ecu.h; docs/c_twin.md "The C ECU").
 *
 * What mirrors what: receive -> can_io.mailbox.Mailboxes.receive and Mailbox.receive (frame
 * acceptance, E2E: can_io/e2e.py); latch -> Mailboxes.latch; the inputs of ladder_step ->
 * can_io.nodes.controller.FixedCycle.step; the frames -> can_io.nodes.ecu.EcuNode.run_cycle.
 * Every number of the bus comes from the generated ladder_dbc.h (cantools) and ladder_bus.h.
 */
#include "ladder_ecu.h"

#include <string.h>

#include "ladder_bus.h"
#include "ladder_dbc.h"

/* what the ECU knows of one input message */
typedef struct {
    uint32_t frame_id;
    uint8_t length;             /* DLC, bytes */
    uint16_t data_id;           /* E2E Data ID */
    uint8_t crc_byte;
    int64_t timeout_us;         /* stale when the last valid frame is older, us */
} input_spec_t;

/* compile-time check: ladder_ecu.h names as many inputs as the DBC routes to the ECU */
typedef char ladder_ecu_inputs_match_the_dbc[LADDER_ECU_N_INPUTS == LADDER_BUS_N_INPUTS ? 1 : -1];

static const input_spec_t INPUTS[LADDER_ECU_N_INPUTS] = {
    {LADDER_DBC_HAND_LEVER_FRAME_ID, LADDER_DBC_HAND_LEVER_LENGTH, LADDER_BUS_HAND_LEVER_DATA_ID,
     LADDER_BUS_HAND_LEVER_CRC_BYTE, LADDER_BUS_HAND_LEVER_TIMEOUT_US},
    {LADDER_DBC_TIP_GYRO_FRAME_ID, LADDER_DBC_TIP_GYRO_LENGTH, LADDER_BUS_TIP_GYRO_DATA_ID,
     LADDER_BUS_TIP_GYRO_CRC_BYTE, LADDER_BUS_TIP_GYRO_TIMEOUT_US},
    {LADDER_DBC_STRAIN_GAUGE_FRAME_ID, LADDER_DBC_STRAIN_GAUGE_LENGTH, LADDER_BUS_STRAIN_GAUGE_DATA_ID,
     LADDER_BUS_STRAIN_GAUGE_CRC_BYTE, LADDER_BUS_STRAIN_GAUGE_TIMEOUT_US},
    {LADDER_DBC_ANGLE_ENCODER_FRAME_ID, LADDER_DBC_ANGLE_ENCODER_LENGTH, LADDER_BUS_ANGLE_ENCODER_DATA_ID,
     LADDER_BUS_ANGLE_ENCODER_CRC_BYTE, LADDER_BUS_ANGLE_ENCODER_TIMEOUT_US},
    {LADDER_DBC_LENGTH_LOAD_FRAME_ID, LADDER_DBC_LENGTH_LOAD_LENGTH, LADDER_BUS_LENGTH_LOAD_DATA_ID,
     LADDER_BUS_LENGTH_LOAD_CRC_BYTE, LADDER_BUS_LENGTH_LOAD_TIMEOUT_US},
};

static const uint32_t KNOWN_IDS[LADDER_BUS_N_KNOWN_IDS] = LADDER_BUS_KNOWN_IDS;

static const uint32_t OWN_IDS[LADDER_ECU_TX_FRAMES] = {
    LADDER_DBC_VALVE_COMMAND_FRAME_ID, LADDER_DBC_ECU_STATUS_FRAME_ID, LADDER_DBC_ECU_DIAG_OBSERVER_FRAME_ID,
    LADDER_DBC_ECU_DIAG_REFERENCE_FRAME_ID, LADDER_DBC_ECU_DIAG_CONTROL_FRAME_ID,
};

/* ---- E2E (can_io/e2e.py) ---- */

static uint8_t crc8_update(uint8_t reg, uint8_t byte)
{
    unsigned bit;
    reg = (uint8_t)(reg ^ byte);
    for (bit = 0u; bit < 8u; bit++) {
        reg = (uint8_t)((reg & 0x80u) ? ((unsigned)reg << 1) ^ LADDER_BUS_CRC8_POLYNOMIAL : (unsigned)reg << 1);
    }
    return reg;
}

/* CRC-8 SAE J1850 over the Data ID (low byte, high byte) and every byte but the CRC byte */
static uint8_t e2e_crc(const uint8_t *data, unsigned length, uint16_t data_id, unsigned crc_byte)
{
    uint8_t reg = crc8_update(crc8_update(LADDER_BUS_CRC8_INITIAL, (uint8_t)(data_id & 0xFFu)),
                              (uint8_t)(data_id >> 8));
    unsigned i;
    for (i = 0u; i < length; i++) {
        if (i != crc_byte) {
            reg = crc8_update(reg, data[i]);
        }
    }
    return (uint8_t)(reg ^ LADDER_BUS_CRC8_FINAL_XOR);
}

/* ---- reception ---- */

static int input_of(uint32_t can_id)
{
    int input;
    for (input = 0; input < LADDER_ECU_N_INPUTS; input++) {
        if (INPUTS[input].frame_id == can_id) {
            return input;
        }
    }
    return -1;
}

static int is_known(uint32_t can_id)
{
    unsigned i;
    for (i = 0u; i < LADDER_BUS_N_KNOWN_IDS; i++) {
        if (KNOWN_IDS[i] == can_id) {
            return 1;
        }
    }
    return 0;
}

/* a frame that reaches no mailbox, counted by its first kind (can_io.mailbox.REJECTED_KINDS) */
static void count_rejected(ladder_ecu_t *ecu, const ladder_ecu_frame_t *frame)
{
    if (frame->can_id & LADDER_ECU_ERR_FLAG) {
        ecu->error++;
    } else if (frame->can_id & LADDER_ECU_RTR_FLAG) {
        ecu->remote++;
    } else if (!frame->fd && is_known(frame->can_id)) {
        ecu->ignored++;
    } else if (frame->can_id & LADDER_ECU_EFF_FLAG) {
        ecu->extended++;
    } else if (frame->fd) {
        ecu->fd++;
    } else {
        ecu->unknown_id++;
    }
}

/* the raw values of a checked payload of input message `input` into *values (the fields it
 * feeds, as FixedCycle maps them: can_io.contract.INPUT_SIGNALS); returns its alive counter */
static uint8_t unpack_input(int input, const uint8_t *data, size_t length, ladder_inputs_t *values)
{
    union {
        struct ladder_dbc_hand_lever_t lever;
        struct ladder_dbc_tip_gyro_t gyro;
        struct ladder_dbc_strain_gauge_t strain;
        struct ladder_dbc_angle_encoder_t encoder;
        struct ladder_dbc_length_load_t length_load;
    } m;  /* the payload's message; a checked payload always unpacks */
    switch (input) {
    case LADDER_ECU_HAND_LEVER:
        (void)ladder_dbc_hand_lever_unpack(&m.lever, data, length);
        values->lever = m.lever.lever_position;
        values->deadman = m.lever.lever_deadman;
        return m.lever.lever_alive_counter;
    case LADDER_ECU_TIP_GYRO:
        (void)ladder_dbc_tip_gyro_unpack(&m.gyro, data, length);
        values->gyro = m.gyro.gyro_pitch_rate;
        return m.gyro.gyro_alive_counter;
    case LADDER_ECU_STRAIN_GAUGE:
        (void)ladder_dbc_strain_gauge_unpack(&m.strain, data, length);
        values->strain = m.strain.strain_base_strain;
        return m.strain.strain_alive_counter;
    case LADDER_ECU_ANGLE_ENCODER:
        (void)ladder_dbc_angle_encoder_unpack(&m.encoder, data, length);
        values->angle = m.encoder.encoder_raise_angle;
        return m.encoder.encoder_alive_counter;
    default:
        (void)ladder_dbc_length_load_unpack(&m.length_load, data, length);
        values->length = m.length_load.length_load_ladder_length;
        values->load = m.length_load.length_load_cage_load;
        return m.length_load.length_load_alive_counter;
    }
}

int ladder_ecu_init(ladder_ecu_t *ecu, int law, int observer)
{
    if (ladder_initial_state(&ecu->cycle, law, observer) != 0) {
        return -1;  /* the cycle's state untouched, and so the rest */
    }
    memset(&ecu->latched, 0, sizeof ecu->latched);
    memset(ecu->boxes, 0, sizeof ecu->boxes);
    ecu->error = ecu->remote = ecu->extended = ecu->fd = ecu->unknown_id = ecu->ignored = 0u;
    ecu->cycles = 0u;
    ecu->law = (uint8_t)law;
    ecu->observer = (uint8_t)observer;
    ecu->state = ecu->cycle.mode;
    return 0;
}

int ladder_ecu_receive(ladder_ecu_t *ecu, const ladder_ecu_frame_t *frame, int64_t t_us)
{
    const int input = frame->fd ? -1 : input_of(frame->can_id);
    const input_spec_t *spec;
    ladder_ecu_mailbox_t *box;
    ladder_inputs_t decoded;
    uint8_t counter;
    unsigned jump;
    if (input < 0) {
        count_rejected(ecu, frame);
        return LADDER_ECU_RX_NOT_INPUT;
    }
    spec = &INPUTS[input];
    box = &ecu->boxes[input];
    if (frame->len != spec->length) {
        box->dlc++;
        return LADDER_ECU_RX_DLC;
    }
    if (e2e_crc(frame->data, spec->length, spec->data_id, spec->crc_byte) != frame->data[spec->crc_byte]) {
        box->crc++;
        return LADDER_ECU_RX_CRC;
    }
    decoded = ecu->latched;
    counter = unpack_input(input, frame->data, spec->length, &decoded);
    jump = box->received ? ((unsigned)counter - box->counter) % LADDER_BUS_COUNTER_MODULUS : 1u;
    if (jump == 0u) {
        box->counter_repeat++;
        return LADDER_ECU_RX_REPEATED;
    }
    if (jump > 1u) {
        box->counter_skip++;
        box->frames_lost += jump - 1u;
    }
    if (box->received && t_us < box->received_us) {
        t_us = box->received_us;  /* out of time order: taken at the last frame's time */
    }
    ecu->latched = decoded;
    box->received = 1u;
    box->counter = counter;
    box->received_us = t_us;
    box->accepted++;
    return jump > 1u ? LADDER_ECU_RX_SKIPPED : LADDER_ECU_RX_ACCEPTED;
}

/* ---- the cycle ---- */

/* Mailboxes.latch: 1 when input `input` has a valid frame at most its timeout old at now_us */
static uint8_t latch_fresh(ladder_ecu_t *ecu, int input, int64_t now_us)
{
    ladder_ecu_mailbox_t *box = &ecu->boxes[input];
    const uint8_t fresh = box->received && now_us - box->received_us <= INPUTS[input].timeout_us;
    if (!fresh) {
        box->stale_latches++;
    }
    return fresh;
}

/* shr_round(value * multiplier, shift) saturated to low..high (can_io.contract.DIAGNOSTICS) */
static int32_t diagnostic(int32_t value, int64_t multiplier, int shift, int32_t low, int32_t high)
{
    const int64_t raw = fxp_shr_round((int64_t)value * multiplier, shift);
    return raw < low ? low : raw > high ? high : (int32_t)raw;
}

#define SCALED_DIAGNOSTIC(value, SIGNAL) \
    diagnostic((value), LADDER_BUS_##SIGNAL##_MULTIPLIER, LADDER_BUS_##SIGNAL##_SHIFT, \
               LADDER_BUS_##SIGNAL##_RAW_MIN, LADDER_BUS_##SIGNAL##_RAW_MAX)
#define FAULT_BIT(code, BIT) ((uint8_t)(((code) & LADDER_SM_##BIT) != 0u))

/* the E2E frame of a packed payload: id, length, alive counter already packed, CRC filled in */
static void seal(ladder_ecu_frame_t *frame, uint32_t frame_id, int packed, uint16_t data_id, unsigned crc_byte)
{
    frame->can_id = frame_id;
    frame->fd = 0u;
    frame->len = (uint8_t)(packed > 0 ? packed : 0);
    frame->data[crc_byte] = e2e_crc(frame->data, frame->len, data_id, crc_byte);
}

/* message struct *m of the DBC message NAME (ladder_dbc_<name>_pack) packed into *frame and sealed */
#define PACK_AND_SEAL(frame, name, NAME, m) \
    seal((frame), LADDER_DBC_##NAME##_FRAME_ID, ladder_dbc_##name##_pack((frame)->data, (m), LADDER_ECU_MAX_DATA), \
         LADDER_BUS_##NAME##_DATA_ID, LADDER_BUS_##NAME##_CRC_BYTE)

static void pack_valve(const ladder_ecu_t *ecu, uint32_t k, uint8_t alive, const ladder_outputs_t *o,
                       ladder_ecu_frame_t *frame)
{
    struct ladder_dbc_valve_command_t m;
    memset(&m, 0, sizeof m);
    m.valve_alive_counter = alive;
    m.valve_command = o->valve;
    m.valve_ecu_cycle = (uint16_t)(k & LADDER_BUS_CYCLE_MASK);
    m.valve_latched_lever_counter = ecu->boxes[LADDER_ECU_HAND_LEVER].counter;
    m.valve_latched_gyro_counter = ecu->boxes[LADDER_ECU_TIP_GYRO].counter;
    m.valve_latched_strain_counter = ecu->boxes[LADDER_ECU_STRAIN_GAUGE].counter;
    m.valve_latched_encoder_counter = ecu->boxes[LADDER_ECU_ANGLE_ENCODER].counter;
    m.valve_latched_length_load_counter = ecu->boxes[LADDER_ECU_LENGTH_LOAD].counter;
    PACK_AND_SEAL(frame, valve_command, VALVE_COMMAND, &m);
}

static void pack_status(const ladder_ecu_t *ecu, uint32_t k, uint8_t alive, const ladder_outputs_t *o,
                        const ladder_inputs_t *inputs, ladder_ecu_frame_t *frame)
{
    struct ladder_dbc_ecu_status_t m;
    const uint16_t code = o->fault_code;
    memset(&m, 0, sizeof m);
    m.status_alive_counter = alive;
    m.status_mode = ecu->law;
    m.status_state = o->mode;
    m.status_observer = ecu->observer;
    m.status_lever_timeout = (uint8_t)!inputs->lever_fresh;
    m.status_gyro_timeout = (uint8_t)!inputs->gyro_fresh;
    m.status_strain_timeout = (uint8_t)!inputs->strain_fresh;
    m.status_encoder_timeout = (uint8_t)!inputs->angle_fresh;
    m.status_length_load_timeout = (uint8_t)!inputs->length_load_fresh;
    m.status_schedule_clamped = (uint8_t)(o->schedule_clamped == 1u);
    m.status_saturated = (uint8_t)(o->saturated == 1u);
    m.status_saturation_count = (uint8_t)(o->saturations & LADDER_BUS_SATURATION_COUNT_MASK);
    m.status_fault_lever_stale = FAULT_BIT(code, LEVER_STALE);
    m.status_fault_angle_stale = FAULT_BIT(code, ANGLE_STALE);
    m.status_fault_strain_stale = FAULT_BIT(code, STRAIN_STALE);
    m.status_fault_gyro_stale = FAULT_BIT(code, GYRO_STALE);
    m.status_fault_length_load_stale = FAULT_BIT(code, LENGTH_LOAD_STALE);
    m.status_fault_lever_range = FAULT_BIT(code, LEVER_RANGE);
    m.status_fault_angle_range = FAULT_BIT(code, ANGLE_RANGE);
    m.status_fault_strain_range = FAULT_BIT(code, STRAIN_RANGE);
    m.status_fault_gyro_range = FAULT_BIT(code, GYRO_RANGE);
    m.status_fault_length_range = FAULT_BIT(code, LENGTH_RANGE);
    m.status_fault_load_range = FAULT_BIT(code, LOAD_RANGE);
    m.status_fault_angle_jump = FAULT_BIT(code, ANGLE_JUMP);
    m.status_fault_length_jump = FAULT_BIT(code, LENGTH_JUMP);
    m.status_fault_load_jump = FAULT_BIT(code, LOAD_JUMP);
    m.status_ecu_cycle = (uint16_t)(k & LADDER_BUS_CYCLE_MASK);
    PACK_AND_SEAL(frame, ecu_status, ECU_STATUS, &m);
}

static void pack_diagnostics(uint8_t alive, const ladder_outputs_t *o, ladder_ecu_frame_t frames[3])
{
    struct ladder_dbc_ecu_diag_observer_t observer;
    struct ladder_dbc_ecu_diag_reference_t reference;
    struct ladder_dbc_ecu_diag_control_t control;
    memset(&observer, 0, sizeof observer);
    memset(&reference, 0, sizeof reference);
    memset(&control, 0, sizeof control);
    observer.diag_obs_alive_counter = alive;
    observer.diag_obs_v0_hat = (int16_t)SCALED_DIAGNOSTIC(o->v0_hat, DIAG_OBS_V0_HAT);
    observer.diag_obs_v1_hat = (int16_t)SCALED_DIAGNOSTIC(o->v1_hat, DIAG_OBS_V1_HAT);
    observer.diag_obs_offset_hat = (int16_t)SCALED_DIAGNOSTIC(o->offset_hat, DIAG_OBS_OFFSET_HAT);
    PACK_AND_SEAL(&frames[0], ecu_diag_observer, ECU_DIAG_OBSERVER, &observer);
    reference.diag_ref_alive_counter = alive;
    reference.diag_ref_z1_ref = SCALED_DIAGNOSTIC(o->z1_ref, DIAG_REF_Z1_REF);
    reference.diag_ref_z2_ref = (int16_t)SCALED_DIAGNOSTIC(o->z2_ref, DIAG_REF_Z2_REF);
    PACK_AND_SEAL(&frames[1], ecu_diag_reference, ECU_DIAG_REFERENCE, &reference);
    control.diag_ctl_alive_counter = alive;
    control.diag_ctl_z3_ref = (int16_t)SCALED_DIAGNOSTIC(o->z3_ref, DIAG_CTL_Z3_REF);
    control.diag_ctl_u_ff = (int16_t)SCALED_DIAGNOSTIC(o->u_ff, DIAG_CTL_U_FF);
    control.diag_ctl_u_fb = (int16_t)SCALED_DIAGNOSTIC(o->u_fb, DIAG_CTL_U_FB);
    PACK_AND_SEAL(&frames[2], ecu_diag_control, ECU_DIAG_CONTROL, &control);
}

unsigned ladder_ecu_cycle(ladder_ecu_t *ecu, int64_t t_us, ladder_ecu_frame_t out[LADDER_ECU_TX_FRAMES])
{
    const uint32_t k = ecu->cycles;
    const uint8_t alive = (uint8_t)(k % LADDER_BUS_COUNTER_MODULUS);
    ladder_inputs_t inputs = ecu->latched;
    ladder_outputs_t outputs;
    inputs.lever_fresh = latch_fresh(ecu, LADDER_ECU_HAND_LEVER, t_us);
    inputs.gyro_fresh = latch_fresh(ecu, LADDER_ECU_TIP_GYRO, t_us);
    inputs.strain_fresh = latch_fresh(ecu, LADDER_ECU_STRAIN_GAUGE, t_us);
    inputs.angle_fresh = latch_fresh(ecu, LADDER_ECU_ANGLE_ENCODER, t_us);
    inputs.length_load_fresh = latch_fresh(ecu, LADDER_ECU_LENGTH_LOAD, t_us);
    ladder_step(&ecu->cycle, &inputs, &outputs);
    ecu->cycles = k + 1u;
    ecu->state = outputs.mode;
    pack_valve(ecu, k, alive, &outputs, &out[0]);
    pack_status(ecu, k, alive, &outputs, &inputs, &out[1]);
    pack_diagnostics(alive, &outputs, &out[2]);
    return LADDER_ECU_TX_FRAMES;
}

void ladder_ecu_counts(const ladder_ecu_t *ecu, ladder_ecu_counts_t *counts)
{
    int input;
    memset(counts, 0, sizeof *counts);
    counts->error = ecu->error;
    counts->remote = ecu->remote;
    counts->extended = ecu->extended;
    counts->fd = ecu->fd;
    counts->unknown_id = ecu->unknown_id;
    counts->ignored = ecu->ignored;
    for (input = 0; input < LADDER_ECU_N_INPUTS; input++) {
        const ladder_ecu_mailbox_t *box = &ecu->boxes[input];
        counts->accepted += box->accepted;
        counts->dlc += box->dlc;
        counts->crc += box->crc;
        counts->counter_repeat += box->counter_repeat;
        counts->counter_skip += box->counter_skip;
        counts->frames_lost += box->frames_lost;
        counts->stale += box->stale_latches;
    }
}

uint32_t ladder_ecu_cycles(const ladder_ecu_t *ecu)
{
    return ecu->cycles;
}

uint8_t ladder_ecu_state(const ladder_ecu_t *ecu)
{
    return ecu->state;
}

int ladder_ecu_is_own(uint32_t can_id)
{
    unsigned i;
    for (i = 0u; i < LADDER_ECU_TX_FRAMES; i++) {
        if (OWN_IDS[i] == can_id) {
            return 1;
        }
    }
    return 0;
}
