/* rtt_probe.c: round trip through the firmware, as the plant sees it: an
 * ENCODER_FEEDBACK frame sent -> the TORQUE_SETPOINT answering its tick
 * received, on the firmware's own CAN link code (firmware/port/linux,
 * can_link.h) and the cantools-generated codec. The firmware must run in
 * lockstep on the same bus and node (it answers every encoder frame).
 * Prints one JSON object: samples, lost, p50/p99/max/mean in us.
 * Usage: rtt_probe --can SPEC [--node N] [--count K] [--warmup W] */
#include <errno.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "arm.h"
#include "can_link.h"

static int cmp_i64(const void *a, const void *b)
{
    const int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    const char *spec = NULL;
    long count = 20000, warmup = 500;
    unsigned node = 1;
    for (int i = 1; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--can") == 0) spec = argv[i + 1];
        else if (strcmp(argv[i], "--node") == 0) node = (unsigned)atoi(argv[i + 1]);
        else if (strcmp(argv[i], "--count") == 0) count = atol(argv[i + 1]);
        else if (strcmp(argv[i], "--warmup") == 0) warmup = atol(argv[i + 1]);
        else { fprintf(stderr, "rtt_probe: unknown option %s\n", argv[i]); return 2; }
    }
    if (spec == NULL || count < 1 || node > 15) {
        fprintf(stderr, "usage: rtt_probe --can SPEC [--node N] [--count K] [--warmup W]\n");
        return 2;
    }
    char err[256] = "";
    fw_can_link_t *link = fw_link_open(spec, false, err, sizeof err);
    if (link == NULL) {
        fprintf(stderr, "rtt_probe: %s\n", err);
        return 1;
    }
    const fw_link_filter_t only_torque = {.id = ARM_TORQUE_SETPOINT_FRAME_ID | node, .mask = 0x7FF};
    fw_link_set_filter(link, &only_torque, 1);
    int64_t *rtt = malloc(sizeof *rtt * (size_t)count);
    if (rtt == NULL) return 1;
    long n = 0, lost = 0;
    struct arm_encoder_feedback_t enc = {.enc_q1 = 39322, .enc_q2 = -78643};  /* home 0, 0.6, -1.2 */
    for (long k = 0; n < count && lost < 100; k++) {
        enc.enc_tick = (uint8_t)(k & 0x7F);
        fw_can_frame_t f = {.id = ARM_ENCODER_FEEDBACK_FRAME_ID | node, .len = 8};
        arm_encoder_feedback_pack(f.data, &enc, sizeof f.data);
        struct timespec a, b;
        clock_gettime(CLOCK_MONOTONIC, &a);
        if (fw_link_send(link, &f) != 0) {
            lost++;
            continue;
        }
        const int64_t deadline = fw_link_now_us() + 100000;
        bool got = false;
        while (!got) {
            int64_t left = deadline - fw_link_now_us();
            if (left <= 0) break;
            fw_can_frame_t r;
            int rc = fw_link_recv(link, &r, left);
            if (rc == 1 && r.id == (ARM_TORQUE_SETPOINT_FRAME_ID | node) && r.len == 8 &&
                (r.data[0] & 0x7Fu) == enc.enc_tick) {
                got = true;
            } else if (rc == 0) {
                break;
            }
        }
        clock_gettime(CLOCK_MONOTONIC, &b);
        if (!got) {
            lost++;
            continue;
        }
        if (k >= warmup) {
            rtt[n++] = (int64_t)(b.tv_sec - a.tv_sec) * 1000000000LL + (b.tv_nsec - a.tv_nsec);
        }
    }
    fw_link_close(link);
    if (n == 0) {
        fprintf(stderr, "rtt_probe: no answer from the firmware (%ld lost)\n", lost);
        return 1;
    }
    qsort(rtt, (size_t)n, sizeof *rtt, cmp_i64);
    double sum = 0;
    for (long k = 0; k < n; k++) sum += (double)rtt[k];
    printf("{\"samples\": %ld, \"lost\": %ld, \"p50_us\": %.1f, \"p99_us\": %.1f, "
           "\"max_us\": %.1f, \"mean_us\": %.1f}\n", n, lost, (double)rtt[n / 2] / 1e3,
           (double)rtt[(long)((double)n * 0.99)] / 1e3, (double)rtt[n - 1] / 1e3,
           sum / (double)n / 1e3);
    free(rtt);
    return 0;
}
