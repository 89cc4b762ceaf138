/*
 * ladder_ecu.h - the portable C ECU node: can_io/nodes/ecu.py (EcuNode with FixedCycle) in C99
 * (docs/c_twin.md "The C ECU").
 *
 * Received frames go through the frame acceptance rules of docs/can.md (error, remote, 29-bit
 * and FD frames are never data; the same kinds, order and counters as can_io.mailbox.Mailboxes)
 * into one mailbox per input message with E2E checks (DLC, CRC-8 SAE J1850 with the Data ID,
 * alive counter sequence) and freshness (stale 3 cycle times after the last valid frame). Each
 * 10 ms cycle latches the mailboxes, runs ladder_step of ladder_cycle.c unchanged, and packs
 * the cycle's five frames with the cantools codec ladder_dbc.h (generated from dbc/ladder.dbc).
 *
 * No I/O, no clock, no malloc: the platform part (ladder_ecu_linux.c, an MCU's drivers) passes
 * frames and its monotonic time in microseconds, and sends what ladder_ecu_cycle returns.
 */
#ifndef LADDER_ECU_H
#define LADDER_ECU_H

#include <stdint.h>

#include "ladder_cycle.h"

#define LADDER_ECU_EFF_FLAG 0x80000000u   /* SocketCAN CAN_EFF_FLAG: 29-bit id */
#define LADDER_ECU_RTR_FLAG 0x40000000u   /* CAN_RTR_FLAG: remote frame */
#define LADDER_ECU_ERR_FLAG 0x20000000u   /* CAN_ERR_FLAG: error frame */
#define LADDER_ECU_MAX_DATA 64u           /* CAN FD payload */
#define LADDER_ECU_TX_FRAMES 5u           /* frames a cycle sends */

/* verdicts of ladder_ecu_receive (can_io.e2e.E2EStatus, and None: not an input) */
#define LADDER_ECU_RX_ACCEPTED 0    /* in sequence, stored */
#define LADDER_ECU_RX_SKIPPED 1     /* stored, after a gap of the alive counter */
#define LADDER_ECU_RX_DLC 2         /* rejected: wrong length */
#define LADDER_ECU_RX_CRC 3         /* rejected: wrong CRC */
#define LADDER_ECU_RX_REPEATED 4    /* rejected: alive counter repeated */
#define LADDER_ECU_RX_NOT_INPUT 5   /* reached no mailbox, counted by kind */

/* the input messages, in the order of can_io.contract.INPUT_MESSAGES */
enum {
    LADDER_ECU_HAND_LEVER,
    LADDER_ECU_TIP_GYRO,
    LADDER_ECU_STRAIN_GAUGE,
    LADDER_ECU_ANGLE_ENCODER,
    LADDER_ECU_LENGTH_LOAD,
    LADDER_ECU_N_INPUTS
};

typedef struct {
    uint32_t can_id;   /* id | flags, SocketCAN's can_id layout */
    uint8_t fd;        /* 1: a CAN FD frame */
    uint8_t len;       /* payload bytes, 0..64 */
    uint8_t data[LADDER_ECU_MAX_DATA];
} ladder_ecu_frame_t;

/* received frames by kind, in the order and with the names of EcuNode.frame_counts() */
typedef struct {
    uint32_t accepted, error, remote, extended, fd, unknown_id, ignored,
             dlc, crc, counter_repeat, counter_skip, frames_lost, stale;
} ladder_ecu_counts_t;

/* one input's mailbox (can_io.mailbox.Mailbox); its values live in ladder_ecu_t.latched */
typedef struct {
    uint8_t received;           /* 1 after the first valid frame */
    uint8_t counter;            /* alive counter of the last valid frame */
    int64_t received_us;        /* reception time of the last valid frame, us */
    uint32_t accepted, dlc, crc, counter_repeat, counter_skip, frames_lost;
    uint32_t stale_latches;     /* latches that found it not fresh */
} ladder_ecu_mailbox_t;

/* whole ECU state, statically allocatable */
typedef struct {
    ladder_state_t cycle;       /* ladder_step's state */
    ladder_inputs_t latched;    /* the values of each input's last valid frame (0 before one) */
    ladder_ecu_mailbox_t boxes[LADDER_ECU_N_INPUTS];
    uint32_t error, remote, extended, fd, unknown_id, ignored;  /* frames that reached no mailbox */
    uint32_t cycles;            /* cycles run so far: k of the next cycle */
    uint8_t law;                /* LADDER_LAW_*, Status_Mode */
    uint8_t observer;           /* LADDER_OBSERVER_*, Status_Observer */
    uint8_t state;              /* LADDER_SM_* after the last cycle */
} ladder_ecu_t;

/* the power-up ECU (state INIT, no frame received) for a law and an observer variant;
 * 0, or -1 (ecu untouched) when either is unknown */
int ladder_ecu_init(ladder_ecu_t *ecu, int law, int observer);

/* one received frame at t_us (us, caller's monotonic clock); returns a LADDER_ECU_RX_* verdict.
 * Frames older than the last accepted one of their message are taken at its time (never a crash). */
int ladder_ecu_receive(ladder_ecu_t *ecu, const ladder_ecu_frame_t *frame, int64_t t_us);

/* cycle k at t_us: latch, ladder_step, the cycle's frames into out (in send order: ValveCommand,
 * EcuStatus, EcuDiagObserver, EcuDiagReference, EcuDiagControl); returns LADDER_ECU_TX_FRAMES */
unsigned ladder_ecu_cycle(ladder_ecu_t *ecu, int64_t t_us, ladder_ecu_frame_t out[LADDER_ECU_TX_FRAMES]);

void ladder_ecu_counts(const ladder_ecu_t *ecu, ladder_ecu_counts_t *counts);
uint32_t ladder_ecu_cycles(const ladder_ecu_t *ecu);      /* cycles run so far */
uint8_t ladder_ecu_state(const ladder_ecu_t *ecu);        /* LADDER_SM_INIT.._FAULT (0..3) */
/* 1: can_id (no flag bits) is a base data frame the ECU sends; the caller checks it is not FD */
int ladder_ecu_is_own(uint32_t can_id);

#endif /* LADDER_ECU_H */
