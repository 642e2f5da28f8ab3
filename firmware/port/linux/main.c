/*
 * armfw: the firmware core on the virtual SocketCAN target.
 *
 * A Linux executable that runs firmware/core's controller against a CAN link
 * (SocketCAN or python-can's udp_multicast wire format, see can_link.h),
 * either in real time on a monotonic 1 kHz timer or in lockstep with the
 * plant's encoder frames. Configuration arrives on the command line in SI
 * units (the Python launcher reads the TOML files in configs/); this port converts it to
 * the core's Q formats once at start-up. Floating point is allowed here, in
 * the port only.
 */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <time.h>

#include "arm.h"
#include "can_link.h"
#include "fw/ctrl.h"

static volatile sig_atomic_t g_stop, g_mark;

static void on_signal(int sig) { (void)sig; g_stop = 1; }
/* SIGUSR1 (benchmarks): start a measuring window for --stats-json. */
static void on_mark(int sig) { (void)sig; g_mark = 1; }

static void die(const char *fmt, const char *arg)
{
    fprintf(stderr, "armfw: ");
    fprintf(stderr, fmt, arg);
    fputc('\n', stderr);
    exit(2);
}

static double parse_num(const char *s, const char *what)
{
    char *end = NULL;
    errno = 0;
    const double v = strtod(s, &end);
    if (end == s || *end != '\0' || errno != 0 || !isfinite(v)) {
        fprintf(stderr, "armfw: %s: not a finite number: '%s'\n", what, s);
        exit(2);
    }
    return v;
}

/* "a,b,c" -> n numbers */
static void parse_list(const char *s, double *out, int n, const char *what)
{
    char buf[256];
    if (strlen(s) >= sizeof buf) {
        die("%s: argument too long", what);
    }
    strcpy(buf, s);
    char *save = NULL;
    int i = 0;
    for (char *tok = strtok_r(buf, ",", &save); tok != NULL; tok = strtok_r(NULL, ",", &save)) {
        if (i >= n) {
            break;
        }
        out[i++] = parse_num(tok, what);
    }
    if (i != n || strtok_r(NULL, ",", &save) != NULL) {
        fprintf(stderr, "armfw: %s: expected %d comma-separated numbers, got '%s'\n", what, n, s);
        exit(2);
    }
}

static int32_t to_q(double v, int frac_bits, const char *what)
{
    const double scaled = v * (double)(1LL << frac_bits);
    if (!(scaled > -2147483648.0 && scaled < 2147483647.0)) {
        fprintf(stderr, "armfw: %s: %g is out of range for Q%d\n", what, v, frac_bits);
        exit(2);
    }
    return (int32_t)lround(scaled);
}

static uint32_t to_count(double v, const char *what)
{
    if (!(v >= 0 && v < 4e9)) {
        fprintf(stderr, "armfw: %s: %g is out of range\n", what, v);
        exit(2);
    }
    return (uint32_t)lround(v);
}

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

/* ---- run statistics (--stats-json) -----------------------------------------
 * Real time: how late each timer tick started after its slot (1 us bins, the
 * last one open-ended), and the ticks that started more than a period late
 * (a missed deadline). Written once, at exit, for benchmarks. */
#define LATE_BINS 20000
static uint32_t g_late_us[LATE_BINS];

#define MISSED_LOG 200
typedef struct {
    uint64_t ticks;        /* real time: timer ticks run */
    uint64_t missed;       /* ...that started more than one period after their slot */
    uint64_t frames_tx;    /* frames handed to the link */
    uint64_t send_errors;
    int64_t t_start_ns, t_end_ns;   /* since start, or since the last SIGUSR1 */
    uint32_t steps0, frames_rx0;    /* the core's counters at that moment */
    int64_t missed_at_ns[MISSED_LOG], missed_late_us[MISSED_LOG];   /* the first missed ticks */
} run_stats_t;

/* A measuring window starts now: counters and histogram from zero. */
static void mark_stats(run_stats_t *st, const fw_ctrl_t *c, int64_t now)
{
    memset(g_late_us, 0, sizeof g_late_us);
    *st = (run_stats_t){.t_start_ns = now, .steps0 = c->steps, .frames_rx0 = c->cnt.frames_rx};
}

static void note_lateness(run_stats_t *st, int64_t now, int64_t late_ns, int64_t period_ns)
{
    int64_t us = late_ns / 1000;
    g_late_us[us < 0 ? 0 : us >= LATE_BINS ? LATE_BINS - 1 : us]++;
    st->ticks++;
    if (late_ns > period_ns) {
        if (st->missed < MISSED_LOG) {
            st->missed_at_ns[st->missed] = now;
            st->missed_late_us[st->missed] = us;
        }
        st->missed++;
    }
}

static void write_stats(const char *path, const run_stats_t *st, const fw_ctrl_t *c,
                        bool lockstep, uint32_t rate_hz)
{
    FILE *f = fopen(path, "w");
    if (f == NULL) {
        fprintf(stderr, "armfw: cannot write %s: %s\n", path, strerror(errno));
        return;
    }
    fprintf(f, "{\"mode\": \"%s\", \"rate_hz\": %u, \"wall_s\": %.6f, \"t_start_s\": %.6f, "
            "\"ticks\": %llu, \"missed\": %llu, \"steps\": %u, \"deadline_misses\": %u, "
            "\"frames_rx\": %u, \"frames_rejected\": %u, \"frames_tx\": %llu, "
            "\"send_errors\": %llu, \"lateness_us\": {",
            lockstep ? "lockstep" : "realtime", rate_hz,
            (double)(st->t_end_ns - st->t_start_ns) * 1e-9, (double)st->t_start_ns * 1e-9,
            (unsigned long long)st->ticks, (unsigned long long)st->missed, c->steps - st->steps0,
            c->cnt.deadline_misses, c->cnt.frames_rx - st->frames_rx0, c->cnt.frames_rejected,
            (unsigned long long)st->frames_tx, (unsigned long long)st->send_errors);
    const char *sep = "";
    for (int k = 0; k < LATE_BINS; k++) {
        if (g_late_us[k] != 0u) {
            fprintf(f, "%s\"%d\": %u", sep, k, g_late_us[k]);
            sep = ", ";
        }
    }
    fputs("}, \"missed_at\": [", f);
    for (uint64_t k = 0; k < st->missed && k < MISSED_LOG; k++) {
        fprintf(f, "%s[%.6f, %lld]", k ? ", " : "", (double)st->missed_at_ns[k] * 1e-9,
                (long long)st->missed_late_us[k]);
    }
    fputs("]}\n", f);
    fclose(f);
}

static void usage(FILE *to)
{
    fputs("usage: armfw --can SPEC [options]\n"
          "  --can SPEC              socketcan:IFNAME or udp_multicast:GROUP[:PORT]\n"
          "  --allow-real-network    let udp_multicast run with a non-loopback interface up\n"
          "  --node N                node id 0..15 (default 1)\n"
          "  --lockstep              one control step per encoder frame (default: real time)\n"
          "  --rate HZ               control rate (default 1000)\n"
          "  --links L0,L1,L2        link lengths, m (default 1,1,1)\n"
          "  --joint-min A,B,C       joint limits, rad (default -3.1415 each)\n"
          "  --joint-max A,B,C       (default 3.1415 each)\n"
          "  --floor Z               workspace floor, m (default -10)\n"
          "  --gains J,P,I,D,ICLAMP  PID gains of joint J (ros_control units)\n"
          "  --effort E0,E1,E2       torque limits, N*m (default 3000 each)\n"
          "  --d-filter-hz F         derivative low-pass cut-off, 0 off (default 0)\n"
          "  --d-on-measurement      differentiate the position, not the error\n"
          "  --masses M0,M1,M2       link masses for gravity compensation, kg (0.5 each)\n"
          "  --casing-mass M         joint casing mass, kg (0.001)\n"
          "  --payload M             end-effector mass, kg (0.01)\n"
          "  --gravity-comp          gravity feed-forward on at start\n"
          "  --max-speed V           joint speed for automatic move times, rad/s (1.5)\n"
          "  --min-move-time S       shortest move, s (0.5)\n"
          "  --max-accel A           joint acceleration of moves, rad/s^2, 0 none (5)\n"
          "  --reach-tol M           goal reached within this distance, m (0.002)\n"
          "  --settle-ticks N        ...for N consecutive ticks (50)\n"
          "  --goal-timeout S        abort a goal after S seconds (10)\n"
          "  --trace-divider N       SETPOINT_TRACE every N ticks, 0 off (2)\n"
          "  --status-hz N           FW_STATUS rate (10)\n"
          "  --encoder-timeout-ms N  real time: FAULT without encoder frames (20)\n"
          "  --encoder-jump RAD      largest plausible joint change per tick (0.05)\n"
          "  --encoder-stale N       stale encoder frames in a row before FAULT (3)\n"
          "  --following-error RAD   following-error limit (0.3)...\n"
          "  --following-error-ms N  ...held this long -> FAULT (100; 0 off)\n"
          "  --joint-limit-margin R  FAULT beyond the joint limits by R rad (0.05)\n"
          "  --saturation-ms N       at the effort limit this long -> FAULT (1000; 0 off)\n"
          "  --host-timeout-ms N     streamed set points must come this often (100; 0 off)\n"
          "  --stats-json PATH       write timing and frame counts as JSON at exit\n"
          "  --quiet                 no start-up line\n", to);
}

int main(int argc, char **argv)
{
    const char *spec = NULL, *stats_json = NULL;
    bool allow_real = false, quiet = false;
    double links[3] = {1, 1, 1}, jmin[3] = {-3.1415, -3.1415, -3.1415},
           jmax[3] = {3.1415, 3.1415, 3.1415}, effort[3] = {3000, 3000, 3000};
    double gains[3][4] = {{2500, 500, 800, 200}, {6000, 2000, 1000, 200}, {3000, 1000, 800, 200}};
    double max_accel = 5.0;
    double floor_z = -10, max_speed = 1.5, min_move = 0.5, reach_tol = 0.002, goal_timeout = 10;
    double rate = 1000, node = 1, settle = 50, trace_div = 2, status_hz = 10, enc_timeout_ms = 20;
    double d_filter_hz = 0, masses[3] = {0.5, 0.5, 0.5}, casing = 0.001, payload = 0.01;
    bool lockstep = false, d_on_meas = false, grav_comp = false;
    double enc_jump = 0.05, enc_stale = 3, fe = 0.3, fe_ms = 100, jl_margin = 0.05, sat_ms = 1000,
           host_to_ms = 100;

    enum { O_CAN = 256, O_ALLOW, O_NODE, O_LOCK, O_RATE, O_LINKS, O_JMIN, O_JMAX, O_FLOOR,
           O_GAINS, O_EFFORT, O_SPEED, O_MINMOVE, O_TOL, O_SETTLE, O_GTO, O_TRACE, O_STATUS,
           O_ENCTO, O_QUIET, O_HELP, O_DFILT, O_DMEAS, O_MASSES, O_CASING, O_PAYLOAD, O_GRAV,
           O_EJUMP, O_ESTALE, O_FE, O_FEMS, O_JLM, O_SATMS, O_HOSTTO, O_ACCEL, O_STATS };
    static const struct option opts[] = {
        {"can", required_argument, 0, O_CAN}, {"allow-real-network", no_argument, 0, O_ALLOW},
        {"node", required_argument, 0, O_NODE}, {"lockstep", no_argument, 0, O_LOCK},
        {"rate", required_argument, 0, O_RATE}, {"links", required_argument, 0, O_LINKS},
        {"joint-min", required_argument, 0, O_JMIN}, {"joint-max", required_argument, 0, O_JMAX},
        {"floor", required_argument, 0, O_FLOOR}, {"gains", required_argument, 0, O_GAINS},
        {"effort", required_argument, 0, O_EFFORT}, {"max-speed", required_argument, 0, O_SPEED},
        {"min-move-time", required_argument, 0, O_MINMOVE},
        {"reach-tol", required_argument, 0, O_TOL}, {"settle-ticks", required_argument, 0, O_SETTLE},
        {"goal-timeout", required_argument, 0, O_GTO},
        {"trace-divider", required_argument, 0, O_TRACE},
        {"status-hz", required_argument, 0, O_STATUS},
        {"encoder-timeout-ms", required_argument, 0, O_ENCTO},
        {"d-filter-hz", required_argument, 0, O_DFILT},
        {"d-on-measurement", no_argument, 0, O_DMEAS},
        {"masses", required_argument, 0, O_MASSES}, {"casing-mass", required_argument, 0, O_CASING},
        {"payload", required_argument, 0, O_PAYLOAD}, {"gravity-comp", no_argument, 0, O_GRAV},
        {"max-accel", required_argument, 0, O_ACCEL},
        {"encoder-jump", required_argument, 0, O_EJUMP},
        {"encoder-stale", required_argument, 0, O_ESTALE},
        {"following-error", required_argument, 0, O_FE},
        {"following-error-ms", required_argument, 0, O_FEMS},
        {"joint-limit-margin", required_argument, 0, O_JLM},
        {"saturation-ms", required_argument, 0, O_SATMS},
        {"host-timeout-ms", required_argument, 0, O_HOSTTO},
        {"stats-json", required_argument, 0, O_STATS},
        {"quiet", no_argument, 0, O_QUIET}, {"help", no_argument, 0, O_HELP}, {0, 0, 0, 0}};
    int o;
    while ((o = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        switch (o) {
        case O_CAN: spec = optarg; break;
        case O_ALLOW: allow_real = true; break;
        case O_NODE: node = parse_num(optarg, "--node"); break;
        case O_LOCK: lockstep = true; break;
        case O_RATE: rate = parse_num(optarg, "--rate"); break;
        case O_LINKS: parse_list(optarg, links, 3, "--links"); break;
        case O_JMIN: parse_list(optarg, jmin, 3, "--joint-min"); break;
        case O_JMAX: parse_list(optarg, jmax, 3, "--joint-max"); break;
        case O_FLOOR: floor_z = parse_num(optarg, "--floor"); break;
        case O_GAINS: {
            double g[5];
            parse_list(optarg, g, 5, "--gains");
            if (g[0] != 0 && g[0] != 1 && g[0] != 2) {
                die("--gains: joint must be 0, 1 or 2, got '%s'", optarg);
            }
            for (int k = 1; k < 5; k++) {
                if (g[k] < 0 || g[k] > 30000) {
                    die("--gains: gains must be within 0..30000, got '%s'", optarg);
                }
                gains[(int)g[0]][k - 1] = g[k];
            }
            break;
        }
        case O_EFFORT: parse_list(optarg, effort, 3, "--effort"); break;
        case O_SPEED: max_speed = parse_num(optarg, "--max-speed"); break;
        case O_MINMOVE: min_move = parse_num(optarg, "--min-move-time"); break;
        case O_TOL: reach_tol = parse_num(optarg, "--reach-tol"); break;
        case O_SETTLE: settle = parse_num(optarg, "--settle-ticks"); break;
        case O_GTO: goal_timeout = parse_num(optarg, "--goal-timeout"); break;
        case O_TRACE: trace_div = parse_num(optarg, "--trace-divider"); break;
        case O_STATUS: status_hz = parse_num(optarg, "--status-hz"); break;
        case O_ENCTO: enc_timeout_ms = parse_num(optarg, "--encoder-timeout-ms"); break;
        case O_DFILT: d_filter_hz = parse_num(optarg, "--d-filter-hz"); break;
        case O_DMEAS: d_on_meas = true; break;
        case O_MASSES: parse_list(optarg, masses, 3, "--masses"); break;
        case O_CASING: casing = parse_num(optarg, "--casing-mass"); break;
        case O_PAYLOAD: payload = parse_num(optarg, "--payload"); break;
        case O_GRAV: grav_comp = true; break;
        case O_ACCEL: max_accel = parse_num(optarg, "--max-accel"); break;
        case O_EJUMP: enc_jump = parse_num(optarg, "--encoder-jump"); break;
        case O_ESTALE: enc_stale = parse_num(optarg, "--encoder-stale"); break;
        case O_FE: fe = parse_num(optarg, "--following-error"); break;
        case O_FEMS: fe_ms = parse_num(optarg, "--following-error-ms"); break;
        case O_JLM: jl_margin = parse_num(optarg, "--joint-limit-margin"); break;
        case O_SATMS: sat_ms = parse_num(optarg, "--saturation-ms"); break;
        case O_HOSTTO: host_to_ms = parse_num(optarg, "--host-timeout-ms"); break;
        case O_STATS: stats_json = optarg; break;
        case O_QUIET: quiet = true; break;
        case O_HELP: case 'h': usage(stdout); return 0;
        default: usage(stderr); return 2;
        }
    }
    if (optind < argc) {
        die("unexpected argument '%s'", argv[optind]);
    }
    if (spec == NULL) {
        die("%s", "--can SPEC is required (socketcan:vcan0 or udp_multicast:GROUP)");
    }
    if (node < 0 || node > 15 || node != floor(node)) {
        die("%s", "--node must be an integer 0..15");
    }
    if (rate < 10 || rate > 20000 || status_hz <= 0 || status_hz > rate || max_speed <= 0) {
        die("%s", "--rate must be 10..20000 Hz, --status-hz 0<N<=rate, --max-speed > 0");
    }
    if (d_filter_hz < 0 || d_filter_hz > rate / 2 || d_filter_hz != floor(d_filter_hz) ||
        payload < 0 || payload > 200 || casing < 0 || casing > 100) {
        die("%s", "--d-filter-hz must be whole Hz below rate/2; --payload 0..200 kg");
    }
    for (int j = 0; j < 3; j++) {
        if (masses[j] < 0 || masses[j] > 100) {
            die("%s", "--masses must be 0..100 kg");
        }
        if (links[j] < 0 || links[j] > 10 || effort[j] <= 0 || effort[j] > 3276 ||
            jmin[j] > jmax[j] || jmin[j] < -M_PI - 1e-3 || jmax[j] > M_PI + 1e-3) {
            die("%s", "links must be 0..10 m, effort 0..3276 N*m, limits within [-pi, pi]");
        }
    }

    fw_ctrl_cfg_t cfg;
    memset(&cfg, 0, sizeof cfg);
    for (int j = 0; j < 3; j++) {
        cfg.kin.l_m_q24[j] = to_q(links[j], 24, "--links");
        cfg.kin.q_min_rad_q28[j] = to_q(jmin[j], 28, "--joint-min");
        cfg.kin.q_max_rad_q28[j] = to_q(jmax[j], 28, "--joint-max");
        fw_pid_cfg_t *pid = &cfg.params.pid[j];
        pid->p_q16 = to_q(gains[j][0], 16, "--gains");
        pid->i_q16 = to_q(gains[j][1], 16, "--gains");
        pid->d_q16 = to_q(gains[j][2], 16, "--gains");
        pid->effort_nm_q16 = to_q(effort[j], 16, "--effort");
        pid->i_clamp_nm_q16 = to_q(fmin(gains[j][3], effort[j]), 16, "--gains");
        pid->d_on_measurement = d_on_meas;
        cfg.params.d_filter_hz[j] = (uint32_t)d_filter_hz;
        cfg.effort_max_nm_q16[j] = pid->effort_nm_q16;
        cfg.params.grav.m_link_kg_q16[j] = to_q(masses[j], 16, "--masses");
    }
    cfg.params.grav.g_m_s2_q16 = to_q(9.81, 16, "g");
    cfg.params.grav.m_casing_kg_q16 = to_q(casing, 16, "--casing-mass");
    cfg.params.grav.m_ee_kg_q16 = to_q(payload, 16, "--payload");
    cfg.params.grav_comp = grav_comp;
    cfg.kin.z_min_m_q24 = to_q(floor_z < -127 ? -127 : floor_z, 24, "--floor");
    cfg.rate_hz = to_count(rate, "--rate");
    cfg.node_id = (uint8_t)node;
    cfg.lockstep = lockstep;
    cfg.params.max_speed_rad_s_q16 = to_q(max_speed, 16, "--max-speed");
    for (int j = 0; j < 3; j++) {
        cfg.params.pid[j].d_alpha_q16 = fw_pid_alpha_q16(cfg.params.d_filter_hz[j], cfg.rate_hz);
    }
    cfg.min_move_ticks = to_count(min_move * rate, "--min-move-time");
    if (max_accel < 0 || max_accel > 1000) {
        die("%s", "--max-accel must be 0..1000 rad/s^2");
    }
    cfg.max_accel_rad_s2_q16 = to_q(max_accel, 16, "--max-accel");
    cfg.reach_tol_m_q24 = to_q(reach_tol, 24, "--reach-tol");
    cfg.settle_ticks = to_count(settle, "--settle-ticks");
    cfg.goal_timeout_ticks = to_count(goal_timeout * rate, "--goal-timeout");
    cfg.trace_divider = to_count(trace_div, "--trace-divider");
    cfg.status_divider = to_count(rate / status_hz, "--status-hz");
    cfg.encoder_timeout_ticks = to_count(enc_timeout_ms * rate / 1000.0, "--encoder-timeout-ms");
    if (enc_jump < 0 || enc_jump > 7 || fe <= 0 || fe > 7 || jl_margin < 0 || jl_margin > 1 ||
        enc_stale < 1) {
        die("%s", "--encoder-jump 0..7 rad, --following-error 0<E<=7 rad, "
                  "--joint-limit-margin 0..1 rad, --encoder-stale >= 1");
    }
    cfg.encoder_jump_rad_q28 = to_q(enc_jump, 28, "--encoder-jump");
    cfg.encoder_stale_limit = to_count(enc_stale, "--encoder-stale");
    cfg.following_error_rad_q28 = to_q(fe, 28, "--following-error");
    cfg.following_error_ticks = to_count(fe_ms * rate / 1000.0, "--following-error-ms");
    cfg.joint_limit_margin_rad_q28 = to_q(jl_margin, 28, "--joint-limit-margin");
    cfg.saturation_ticks = to_count(sat_ms * rate / 1000.0, "--saturation-ms");
    cfg.host_timeout_ticks = to_count(host_to_ms * rate / 1000.0, "--host-timeout-ms");

    char err[256] = "";
    fw_can_link_t *link = fw_link_open(spec, allow_real, err, sizeof err);
    if (link == NULL) {
        fprintf(stderr, "armfw: %s\n", err[0] ? err : "cannot open CAN link");
        return 1;
    }
    /* Only this node's frames and the broadcast e-stop reach the core
     * (fw_ctrl_on_frame ignores every other node's): the link drops the rest,
     * in the kernel where it can. The node id is the low NodeIdBits (4, in
     * dbc/arm.dbc) of the arbitration id, as in fw/ctrl.c. */
    const fw_link_filter_t rx_filter[2] = {{.id = cfg.node_id, .mask = 0x0Fu},
                                           {.id = ARM_ESTOP_FRAME_ID, .mask = 0x7FFu}};
    int frc = fw_link_set_filter(link, rx_filter, 2);
    if (frc != 0) {
        fprintf(stderr, "armfw: warning: no receive filter (%s); every frame is read\n",
                strerror(-frc));
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    sa.sa_handler = on_mark;
    sigaction(SIGUSR1, &sa, NULL);
    if (!lockstep) {
        /* The loop sleeps in ppoll until its next slot; a normal task's
         * default 50 us timer slack would be added to every tick's lateness.
         * (SCHED_FIFO tasks have none; this is for unprivileged runs.) */
        (void)prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
    }

    if (!quiet) {
        fprintf(stderr, "armfw: node %d, %s at %u Hz, on %s\n", (int)node,
                lockstep ? "lockstep" : "real time", cfg.rate_hz, spec);
    }

    static fw_ctrl_t ctrl;
    fw_ctrl_init(&cfg, &ctrl);
    fw_outbox_t out = {.count = 0};
    const int64_t period_ns = 1000000000LL / cfg.rate_hz;
    int64_t next = now_ns() + period_ns;
    run_stats_t st = {.t_start_ns = now_ns()};
    int rc = 0;

    uint8_t last_enc_tick = 0;
    bool had_encoder = false;
    while (!g_stop) {
        if (g_mark) {
            g_mark = 0;
            mark_stats(&st, &ctrl, now_ns());
        }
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
            const int64_t t_tick = now_ns();
            note_lateness(&st, t_tick, t_tick - next, period_ns);
            fw_ctrl_tick(&cfg, &ctrl, &out);
            next += period_ns;
            if (now_ns() > next + period_ns) {
                ctrl.cnt.deadline_misses++;
                next = now_ns() + period_ns; /* resynchronise, do not burst */
            }
        }
        if (out.count > 0u) {
            /* one system call for the step's frames (torque first: the plant waits for it) */
            st.send_errors += fw_link_send_many(link, out.frame, out.count);
            st.frames_tx += out.count;
        }
        out.count = 0;
    }
    st.t_end_ns = now_ns();
    if (!quiet) {
        fprintf(stderr, "armfw: stopped: %u frames in, %u rejected, %u encoder frames lost, "
                "%u deadline misses, %llu send errors\n", ctrl.cnt.frames_rx,
                ctrl.cnt.frames_rejected, ctrl.cnt.encoder_lost, ctrl.cnt.deadline_misses,
                (unsigned long long)st.send_errors);
    }
    if (stats_json != NULL) {
        write_stats(stats_json, &st, &ctrl, lockstep, cfg.rate_hz);
    }
    fw_link_close(link);
    return rc;
}
