/*
 * c_ecu_driver.c - a test driver of the C ECU (tests/tools/core/test_c_ecu_in_the_loop.py): the
 * whole C ECU in one translation unit (ladder_ecu_shared.c, so its static packers are reachable)
 * with a main, built under ASan/UBSan.
 *
 *   c_ecu_driver vectors          the E2E test vectors of docs/can.md through the C packers and
 *                                 the C receiver, one line each: NAME hex bytes
 *   c_ecu_driver garbage SEED N   N random frames (any id and flags, FD or not, 0..64 bytes, some
 *                                 with a good CRC, times that may go backwards), a cycle every 8
 *                                 frames; prints the frame counts as "kind count" lines
 */
#include <stdio.h>
#include <stdlib.h>

#include "ladder_ecu_shared.c"

static void print_frame(const char *name, const ladder_ecu_frame_t *frame)
{
    unsigned i;
    printf("%s", name);
    for (i = 0u; i < frame->len; i++) {
        printf(" %02x", frame->data[i]);
    }
    printf("\n");
}

static int vectors(void)
{
    static ladder_ecu_t ecu;
    ladder_outputs_t outputs;
    ladder_inputs_t inputs;
    ladder_ecu_frame_t frame;
    static const uint8_t lever[4] = {0xc4u, 0x13u, 0xf4u, 0x01u};
    int verdict;
    if (ladder_ecu_init(&ecu, LADDER_LAW_FULL, LADDER_OBSERVER_PAPER) != 0) {
        return 1;
    }
    memset(&outputs, 0, sizeof outputs);
    memset(&inputs, 0, sizeof inputs);
    /* ValveCommand: lever counter 3, command -16384, cycle 0x1234, encoder/strain/gyro/length-load
     * counters 5, 6, 7, 8; alive counter 4 */
    ecu.boxes[LADDER_ECU_HAND_LEVER].counter = 3u;
    ecu.boxes[LADDER_ECU_ANGLE_ENCODER].counter = 5u;
    ecu.boxes[LADDER_ECU_STRAIN_GAUGE].counter = 6u;
    ecu.boxes[LADDER_ECU_TIP_GYRO].counter = 7u;
    ecu.boxes[LADDER_ECU_LENGTH_LOAD].counter = 8u;
    outputs.valve = -16384;
    pack_valve(&ecu, 0x1234u, 4u, &outputs, &frame);
    print_frame("ValveCommand", &frame);
    /* EcuStatus: law 2, state 3, gyro timeout 1, saturated 1, observer 1, saturation count 200,
     * fault bits GyroStale and AngleJump, cycle 0x3456; alive counter 6 */
    outputs.mode = LADDER_SM_FAULT;
    outputs.saturated = 1u;
    outputs.saturations = 200u;
    outputs.fault_code = LADDER_SM_GYRO_STALE | LADDER_SM_ANGLE_JUMP;
    inputs.lever_fresh = inputs.angle_fresh = inputs.strain_fresh = inputs.length_load_fresh = 1u;
    pack_status(&ecu, 0x3456u, 6u, &outputs, &inputs, &frame);
    print_frame("EcuStatus", &frame);
    /* HandLever c4 13 f4 01 received: the verdict and what it latched */
    if (ladder_ecu_init(&ecu, LADDER_LAW_FULL, LADDER_OBSERVER_MIMO) != 0) {
        return 1;
    }
    memset(&frame, 0, sizeof frame);
    frame.can_id = LADDER_DBC_HAND_LEVER_FRAME_ID;
    frame.len = sizeof lever;
    memcpy(frame.data, lever, sizeof lever);
    verdict = ladder_ecu_receive(&ecu, &frame, 0);
    printf("HandLever verdict %d deadman %u position %d counter %u\n", verdict, ecu.latched.deadman,
           ecu.latched.lever, ecu.boxes[LADDER_ECU_HAND_LEVER].counter);
    return 0;
}

/* xorshift64: the garbage's random numbers, reproducible from the seed */
static uint64_t next_random(uint64_t *x)
{
    *x ^= *x << 13;
    *x ^= *x >> 7;
    *x ^= *x << 17;
    return *x;
}

static int garbage(uint64_t seed, long count)
{
    static ladder_ecu_t ecu;
    static const uint32_t FLAGS[4] = {0u, LADDER_ECU_EFF_FLAG, LADDER_ECU_RTR_FLAG, LADDER_ECU_ERR_FLAG};
    ladder_ecu_frame_t frame, out[LADDER_ECU_TX_FRAMES];
    ladder_ecu_counts_t counts;
    uint64_t x = seed | 1u;
    int64_t t_us = 0;
    long i;
    unsigned byte;
    if (ladder_ecu_init(&ecu, LADDER_LAW_FULL, LADDER_OBSERVER_MIMO) != 0) {
        return 1;
    }
    for (i = 0; i < count; i++) {
        const uint64_t r = next_random(&x);
        const int input = (int)(r % (2u * LADDER_ECU_N_INPUTS));  /* half the frames on an input's id */
        if (input < LADDER_ECU_N_INPUTS) {
            frame.can_id = INPUTS[input].frame_id;
        } else {  /* a quarter of the rest on the other DBC ids (ignored), the others on any id */
            frame.can_id = (r >> 8) % 4u == 0u ? KNOWN_IDS[(r >> 10) % LADDER_BUS_N_KNOWN_IDS] : (uint32_t)(r >> 8);
        }
        if ((r >> 40) % 4u == 0u) {
            frame.can_id |= FLAGS[(r >> 42) % 4u];
        }
        frame.fd = (uint8_t)((r >> 44) % 8u == 0u);
        frame.len = (uint8_t)((r >> 47) % 2u == 0u && input < LADDER_ECU_N_INPUTS
                              ? INPUTS[input].length : (r >> 48) % (LADDER_ECU_MAX_DATA + 1u));
        for (byte = 0u; byte < LADDER_ECU_MAX_DATA; byte++) {
            frame.data[byte] = (uint8_t)next_random(&x);
        }
        if (input < LADDER_ECU_N_INPUTS && frame.len == INPUTS[input].length && (r >> 56) % 2u == 0u) {
            frame.data[INPUTS[input].crc_byte] = e2e_crc(frame.data, frame.len, INPUTS[input].data_id,
                                                         INPUTS[input].crc_byte);
        }
        t_us += (int64_t)((r >> 58) % 8u) * 1000 - 1000;  /* now and then back in time */
        (void)ladder_ecu_receive(&ecu, &frame, t_us);
        if (i % 8 == 7) {
            (void)ladder_ecu_cycle(&ecu, t_us, out);
        }
    }
    ladder_ecu_counts(&ecu, &counts);
    printf("accepted %u\nerror %u\nremote %u\nextended %u\nfd %u\nunknown_id %u\nignored %u\ndlc %u\ncrc %u\n"
           "counter_repeat %u\ncounter_skip %u\nframes_lost %u\nstale %u\ncycles %u\n", counts.accepted,
           counts.error, counts.remote, counts.extended, counts.fd, counts.unknown_id, counts.ignored, counts.dlc,
           counts.crc, counts.counter_repeat, counts.counter_skip, counts.frames_lost, counts.stale,
           ladder_ecu_cycles(&ecu));
    return 0;
}

int main(int argc, char **argv)
{
    if (argc == 2 && strcmp(argv[1], "vectors") == 0) {
        return vectors();
    }
    if (argc == 4 && strcmp(argv[1], "garbage") == 0) {
        return garbage(strtoull(argv[2], NULL, 10), strtol(argv[3], NULL, 10));
    }
    fprintf(stderr, "usage: c_ecu_driver vectors | garbage SEED COUNT\n");
    return 2;
}
