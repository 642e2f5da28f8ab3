/*
 * armfw: the firmware core on the virtual SocketCAN target.
 *
 * A Linux executable that runs firmware/core's controller against a CAN link
 * (SocketCAN or python-can's udp_multicast wire format, see can_link.h),
 * either in real time on a monotonic timer or in lockstep with the plant's
 * encoder frames. The configuration starts as the core's default (configs/
 * at build time) and takes the command line in SI units (options.h: the
 * option table, `armfw --help`); the Python launcher passes every option
 * from configs/ (host/armhil/firmware_args.py). What the port sees go wrong
 * at its edge (send errors, missed deadlines, undecodable datagrams) it
 * reports to the core, which counts it in FW_COUNTERS.
 */
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "can_link.h"
#include "fw/ctrl.h"
#include "options.h"

static volatile sig_atomic_t g_stop;
static void on_signal(int sig) { (void)sig; g_stop = 1; }

static int64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

/* Real time: the firmware's 1 kHz timer keeps its own period but is
 * phase-locked to the encoder stream, as a drive's control loop is locked to
 * its SYNC or ADC sample. Each fresh encoder frame moves the next tick a
 * quarter of the way towards arrival + SYNC_OFFSET (at most SYNC_MAX_SLEW of a
 * period per frame), so each step works on a sample a few tens of
 * microseconds old and its answer reaches the plant before the plant's next
 * tick: one tick of loop delay, as in lockstep. Unlocked, the two clocks beat
 * and the delay wanders between one and two ticks, which turns gains with
 * little phase margin (kd*dt/I near 1) into a saturating limit cycle. A late
 * or bursty frame can shift the phase only by the slew limit. */
#define SYNC_OFFSET_NS 50000LL
#define SYNC_MAX_SLEW_DIV 20

static int64_t sync_phase(int64_t next, int64_t t_rx, int64_t period)
{
    int64_t err = next - (t_rx + SYNC_OFFSET_NS);   /* > 0: the tick comes too late */
    err %= period;
    if (err > period / 2) {
        err -= period;
    } else if (err < -period / 2) {
        err += period;
    }
    int64_t slew = err / 4;
    const int64_t lim = period / SYNC_MAX_SLEW_DIV;
    slew = slew > lim ? lim : (slew < -lim ? -lim : slew);
    return next - slew;
}

int main(int argc, char **argv)
{
    static fw_ctrl_cfg_t cfg;
    armfw_args_t args;
    const int prc = armfw_parse(argc, argv, &cfg, &args);
    if (prc != 0) {
        return prc;
    }
    switch (args.action) {
    case ARMFW_HELP: armfw_usage(stdout); return 0;
    case ARMFW_DESCRIBE: armfw_describe_json(stdout); return 0;
    case ARMFW_PRINT: armfw_print_config_json(stdout, &cfg); return 0;
    case ARMFW_RUN: break;
    }
    const char *spec = args.can_spec;
    const bool lockstep = cfg.lockstep, quiet = args.quiet;
    if (spec == NULL) {
        fprintf(stderr, "armfw: --can SPEC is required (socketcan:vcan0 or udp_multicast:GROUP)\n");
        return 2;
    }

    char err[256] = "";
    fw_can_link_t *link = fw_link_open(spec, args.allow_real_network, err, sizeof err);
    if (link == NULL) {
        fprintf(stderr, "armfw: %s\n", err[0] ? err : "cannot open CAN link");
        return 1;
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    if (!quiet) {
        fprintf(stderr, "armfw: node %u, %s at %u Hz, on %s\n", (unsigned)cfg.node_id,
                lockstep ? "lockstep" : "real time", cfg.rate_hz, spec);
    }

    static fw_ctrl_t ctrl;
    fw_ctrl_init(&cfg, &ctrl);
    fw_outbox_t out = {.count = 0};
    const int64_t period_ns = 1000000000LL / cfg.rate_hz;
    int64_t next = now_ns() + period_ns;
    int rc = 0;
    uint8_t last_enc_tick = 0;
    bool had_encoder = false;

    while (!g_stop) {
        const int64_t now = now_ns();
        int64_t wait_us = lockstep ? 100000 : (next - now) / 1000;
        if (wait_us < 0) {
            wait_us = 0;
        }
        fw_can_frame_t f;
        const int r = fw_link_recv(link, &f, wait_us);
        if (r == 1) {
            fw_ctrl_on_frame(&cfg, &ctrl, &f, &out);
            if (!lockstep && ctrl.have_encoder && (!had_encoder || ctrl.enc_tick != last_enc_tick)) {
                /* A fresh encoder sample: pull the timer's phase towards it. */
                next = sync_phase(next, now_ns(), period_ns);
                last_enc_tick = ctrl.enc_tick;
                had_encoder = true;
            }
        } else if (r == -EBADMSG) {
            fw_ctrl_count_undecodable(&ctrl);
        } else if (r < 0 && r != -EINTR && r != -EAGAIN) {
            fprintf(stderr, "armfw: CAN receive failed: %s\n", strerror(-r));
            rc = 1;
            break;
        }
        if (!lockstep && now_ns() >= next) {
            fw_ctrl_tick(&cfg, &ctrl, &out);
            next += period_ns;
            if (now_ns() > next + period_ns) {
                fw_ctrl_count_deadline_miss(&ctrl);
                next = now_ns() + period_ns; /* resynchronise, do not burst */
            }
        }
        for (uint8_t k = 0; k < out.count; k++) {
            if (fw_link_send(link, &out.frame[k]) != 0) {
                fw_ctrl_count_send_error(&ctrl);
            }
        }
        out.count = 0;
    }
    if (!quiet) {
        fprintf(stderr, "armfw: stopped: %u frames in, %u rejected, %u encoder frames lost, "
                "%u deadline misses, %u send errors, %u outbox overflows\n", ctrl.cnt.frames_rx,
                ctrl.cnt.frames_rejected, ctrl.cnt.encoder_lost, ctrl.cnt.deadline_misses,
                ctrl.cnt.send_errors, ctrl.cnt.outbox_overflow);
    }
    fw_link_close(link);
    return rc;
}
