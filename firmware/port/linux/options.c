/* options.c: armfw's command line (options.h): getopt_long over the
 * generated option table, SI decimals handed to the core's setters, and the
 * same table printed for --help, --describe-config and --print-config. */
#include "options.h"

#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fw/ctrl.h"

enum { O_CAN = 256, O_ALLOW, O_QUIET, O_HELP, O_DESCRIBE, O_JSON, O_PRINT, O_STATS, O_READY_FD,
       O_RECORDS,
       O_TABLE = 1000, O_NEGATED = 2000 };

#define MAX_OPTIONS 256

/* What a row of the table sets, as the core describes it. */
typedef struct {
    const char *core_name;
    const char *unit;
    unsigned count;      /* values: 3 per joint, else 1 */
    bool flag;
    double min, max;     /* SI */
    uint8_t param_flags; /* FW_PARAM_F_* for a parameter */
} row_info_t;

static void info_of(const armfw_option_t *o, row_info_t *ri)
{
    memset(ri, 0, sizeof *ri);
    if (o->target == ARMFW_OPT_FIELD) {
        fw_cfg_field_info_t fi;
        (void)fw_cfg_field_info(o->id, &fi);
        ri->core_name = fi.name;
        ri->unit = fi.unit;
        ri->count = fi.count;
        ri->flag = fi.is_flag;
        ri->min = (double)fi.min_nano / 1e9;
        ri->max = (double)fi.max_nano / 1e9;
    } else {
        fw_param_info_t pi;
        (void)fw_param_info(o->id, &pi);
        ri->core_name = pi.name;
        ri->unit = pi.unit;
        ri->count = pi.per_joint ? 3u : 1u;
        ri->flag = (pi.flags & FW_PARAM_F_FLAG) != 0u;
        ri->min = pi.min_q16 / 65536.0;
        ri->max = pi.max_q16 / 65536.0;
        ri->param_flags = pi.flags;
    }
}

/* The SI value of element e (joint e of a parameter). */
static double value_of(const fw_ctrl_cfg_t *cfg, const armfw_option_t *o, unsigned e)
{
    if (o->target == ARMFW_OPT_FIELD) {
        return (double)fw_cfg_field_get(cfg, o->id, e) / 1e9;
    }
    uint32_t v = 0;
    (void)fw_param_get(&cfg->params, (uint8_t)e, o->id, &v);
    return v / 65536.0;
}

/* ---- parsing ------------------------------------------------------------- */

typedef struct {
    bool given;
    unsigned n;
    double v[3];
} pending_t;

/* "a" or "a,b,c": up to 3 finite numbers. */
static bool parse_values(const char *s, pending_t *p)
{
    p->n = 0;
    const char *at = s;
    for (;;) {
        char *end = NULL;
        errno = 0;
        const double v = strtod(at, &end);
        if (end == at || errno != 0 || !isfinite(v) || p->n == 3u) {
            return false;
        }
        p->v[p->n++] = v;
        if (*end == '\0') {
            return true;
        }
        if (*end != ',') {
            return false;
        }
        at = end + 1;
    }
}

static bool to_nano(double v, int64_t *out)
{
    if (!(fabs(v) < 9.0e9)) {  /* beyond every range, and beyond int64 nano */
        return false;
    }
    *out = llround(v * 1e9);
    return true;
}

static void print_range(FILE *to, const row_info_t *ri)
{
    fprintf(to, "%g..%g%s%s", ri->min, ri->max, ri->unit[0] ? " " : "", ri->unit);
    if (ri->param_flags & FW_PARAM_F_WHOLE) {
        fputs(", whole", to);
    }
    if (ri->param_flags & FW_PARAM_F_MAX_EFFORT) {
        fputs(", at most the joint's effort limit", to);
    }
    if (ri->param_flags & FW_PARAM_F_MAX_CEILING) {
        fputs(", at most the joint's --effort", to);
    }
    if (ri->param_flags & FW_PARAM_F_MIN_I_CLAMP) {
        fputs(", at least the joint's --i-clamp", to);
    }
    if (ri->param_flags & FW_PARAM_F_MAX_NYQUIST) {
        fputs(", at most --rate / 2", to);
    }
}

static int refuse(const armfw_option_t *o, const row_info_t *ri, double v, int joint)
{
    fprintf(stderr, "armfw: --%s: %g", o->name, v);
    if (joint >= 0) {
        fprintf(stderr, " (joint %d)", joint);
    }
    fputs(" is refused: the range is ", stderr);
    print_range(stderr, ri);
    fputc('\n', stderr);
    return 2;
}

static int apply_field(fw_ctrl_cfg_t *cfg, const armfw_option_t *o, const pending_t *p)
{
    row_info_t ri;
    info_of(o, &ri);
    for (unsigned e = 0; e < ri.count; e++) {
        const double v = p->v[p->n == 1u ? 0u : e];
        int64_t nano;
        if (!to_nano(v, &nano) || !fw_cfg_field_set(cfg, o->id, e, nano)) {
            return refuse(o, &ri, v, ri.count == 3u ? (int)e : -1);
        }
    }
    return 0;
}

/* Every joint's value of one parameter option; a refusal is reported (one
 * line, 2) only with report, else just returned (2) for a second try. */
static int apply_param(fw_ctrl_cfg_t *cfg, const armfw_option_t *o, uint8_t id, const pending_t *p,
                       bool report)
{
    armfw_option_t as = *o;
    as.target = ARMFW_OPT_PARAM;
    as.id = id;
    row_info_t ri;
    info_of(&as, &ri);
    for (unsigned j = 0; j < ri.count; j++) {
        const double v = p->v[p->n == 1u ? 0u : j];
        int64_t nano;
        const int64_t q16 = to_nano(v, &nano) ? fw_nano_to_q(nano, 16, 0) : -1;
        if (q16 < 0 || q16 > (int64_t)UINT32_MAX ||
            fw_param_set(cfg, &cfg->params, (uint8_t)j, id, (uint32_t)q16) != FW_PARAM_OK) {
            return report ? refuse(o, &ri, v, ri.count == 3u ? (int)j : -1) : 2;
        }
    }
    return 0;
}

int armfw_parse(int argc, char **argv, fw_ctrl_cfg_t *cfg, armfw_args_t *args)
{
    static struct option opts[2 * MAX_OPTIONS + 8];
    static char negated[MAX_OPTIONS][64];
    static pending_t pending[MAX_OPTIONS];
    memset(args, 0, sizeof *args);
    memset(pending, 0, sizeof pending);
    fw_ctrl_cfg_default(cfg);
    if (armfw_option_count > MAX_OPTIONS) {
        fputs("armfw: option table too large\n", stderr);
        return 2;
    }
    unsigned n = 0;
    const struct option port[] = {
        {"can", required_argument, 0, O_CAN}, {"allow-real-network", no_argument, 0, O_ALLOW},
        {"quiet", no_argument, 0, O_QUIET}, {"help", no_argument, 0, O_HELP},
        {"describe-config", no_argument, 0, O_DESCRIBE}, {"json", no_argument, 0, O_JSON},
        {"print-config", no_argument, 0, O_PRINT},
        {"stats-json", required_argument, 0, O_STATS},
        {"ready-fd", required_argument, 0, O_READY_FD},
        {"print-boot-records", no_argument, 0, O_RECORDS},
    };
    for (unsigned k = 0; k < sizeof port / sizeof port[0]; k++) {
        opts[n++] = port[k];
    }
    for (unsigned i = 0; i < armfw_option_count; i++) {
        row_info_t ri;
        info_of(&armfw_options[i], &ri);
        opts[n++] = (struct option){armfw_options[i].name, ri.flag ? no_argument : required_argument,
                                    0, O_TABLE + (int)i};
        if (ri.flag) {
            snprintf(negated[i], sizeof negated[i], "no-%s", armfw_options[i].name);
            opts[n++] = (struct option){negated[i], no_argument, 0, O_NEGATED + (int)i};
        }
    }
    opts[n] = (struct option){0, 0, 0, 0};

    optind = 1;
    int o;
    while ((o = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        if (o >= O_NEGATED) {
            pending_t *p = &pending[o - O_NEGATED];
            *p = (pending_t){true, 1, {0, 0, 0}};
            continue;
        }
        if (o >= O_TABLE) {
            const unsigned i = (unsigned)(o - O_TABLE);
            row_info_t ri;
            info_of(&armfw_options[i], &ri);
            pending_t *p = &pending[i];
            if (ri.flag) {
                *p = (pending_t){true, 1, {1, 0, 0}};
            } else if (!parse_values(optarg, p) || (p->n != 1u && p->n != ri.count)) {
                fprintf(stderr, "armfw: --%s: expected %s, got '%s'\n", armfw_options[i].name,
                        ri.count == 3u ? "1 or 3 comma-separated numbers (one per joint)"
                                       : "one number", optarg);
                return 2;
            } else {
                p->given = true;
            }
            continue;
        }
        switch (o) {
        case O_CAN: args->can_spec = optarg; break;
        case O_ALLOW: args->allow_real_network = true; break;
        case O_QUIET: args->quiet = true; break;
        case O_HELP: case 'h': args->action = ARMFW_HELP; break;
        case O_DESCRIBE: args->action = ARMFW_DESCRIBE; break;
        case O_JSON: args->json = true; break;
        case O_PRINT: args->action = ARMFW_PRINT; break;
        case O_STATS: args->stats_json = optarg; break;
        case O_READY_FD: {
            char *end = NULL;
            const long fd = strtol(optarg, &end, 10);
            if (end == optarg || *end != '\0' || fd < 3 || fd > 1023) {
                fprintf(stderr, "armfw: --ready-fd: expected a file descriptor 3..1023, got '%s'\n",
                        optarg);
                return 2;
            }
            args->ready_fd = (int)fd;
            break;
        }
        case O_RECORDS: args->action = ARMFW_PRINT_RECORDS; break;
        default:
            fputs("armfw: see armfw --help\n", stderr);
            return 2;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "armfw: unexpected argument '%s'\n", argv[optind]);
        return 2;
    }
    /* fields first (a parameter's limits may depend on them), then
     * parameters, each in the table's order */
    for (unsigned i = 0; i < armfw_option_count; i++) {
        const armfw_option_t *opt = &armfw_options[i];
        if (pending[i].given && opt->target == ARMFW_OPT_FIELD) {
            const int rc = apply_field(cfg, opt, &pending[i]);
            if (rc != 0) {
                return rc;
            }
        }
    }
    /* Two passes: a value refused because of a parameter the options set
     * later (an effort_limit below the i_clamp in force, which --i-clamp
     * lowers too: no parameter moves another) gets a second try once every
     * other one is in; only then is it refused, with its reason. */
    static bool again[MAX_OPTIONS];
    memset(again, 0, sizeof again);
    for (int pass = 0; pass < 2; pass++) {
        for (unsigned i = 0; i < armfw_option_count; i++) {
            const armfw_option_t *opt = &armfw_options[i];
            if (!pending[i].given || (pass == 1 && !again[i])) {
                continue;
            }
            const bool report = pass == 1;
            int rc = 0;
            if (opt->has_also) {
                rc = apply_param(cfg, opt, opt->also, &pending[i], report);
            }
            if (rc == 0 && opt->target == ARMFW_OPT_PARAM) {
                rc = apply_param(cfg, opt, opt->id, &pending[i], report);
            }
            if (rc != 0) {
                if (report) {
                    return rc;
                }
                again[i] = true;
            }
        }
    }
    fw_cfg_problem_t problems[16];
    const unsigned np = fw_ctrl_cfg_check(cfg, problems, 16);
    for (unsigned k = 0; k < np && k < 16u; k++) {
        fprintf(stderr, "armfw: configuration refused: %s", problems[k].field);
        if (problems[k].joint >= 0) {
            fprintf(stderr, " (joint %d)", problems[k].joint);
        }
        fprintf(stderr, " %s\n", problems[k].reason);
    }
    return np == 0u ? 0 : 2;
}

/* ---- printing ------------------------------------------------------------ */

static void json_string(FILE *to, const char *s)
{
    fputc('"', to);
    for (; *s; s++) {
        if (*s == '"' || *s == '\\') {
            fputc('\\', to);
        }
        fputc(*s, to);
    }
    fputc('"', to);
}

static void json_values(FILE *to, const fw_ctrl_cfg_t *cfg, const armfw_option_t *o,
                        const row_info_t *ri)
{
    fputc('[', to);
    for (unsigned e = 0; e < ri->count; e++) {
        const double v = value_of(cfg, o, e);
        if (ri->flag) {
            fprintf(to, "%s%s", e ? ", " : "", v != 0.0 ? "true" : "false");
        } else {
            fprintf(to, "%s%.12g", e ? ", " : "", v);
        }
    }
    fputc(']', to);
}

void armfw_usage(FILE *to)
{
    fw_ctrl_cfg_t def;
    fw_ctrl_cfg_default(&def);
    fputs("usage: armfw --can SPEC [options]\n"
          "  --can SPEC             socketcan:IFNAME or udp_multicast:GROUP[:PORT]\n"
          "  --allow-real-network   let udp_multicast run with a non-loopback interface up\n"
          "  --quiet                no start-up line\n"
          "  --describe-config      print the option table as JSON (what the launcher reads)\n"
          "  --print-config         print the configuration these options give, as JSON\n"
          "  --print-boot-records   print it as exact integer records (the M4 image's boot input)\n"
          "  --stats-json FILE      at exit, the run's timing (lateness histogram, misses) as JSON\n"
          "  --ready-fd FD          once frames on the bus reach the controller, write \"ready\\n\"\n"
          "                         to FD and close it (a launcher waits for it)\n"
          "configuration (defaults: configs/*.toml when armfw was built; units and\n"
          "ranges: the firmware core's; V,V,V: one per joint, or one for all):\n", to);
    for (unsigned i = 0; i < armfw_option_count; i++) {
        const armfw_option_t *o = &armfw_options[i];
        row_info_t ri;
        info_of(o, &ri);
        char head[64];
        if (ri.flag) {
            snprintf(head, sizeof head, "--[no-]%s", o->name);
        } else {
            snprintf(head, sizeof head, "--%s %s", o->name, ri.count == 3u ? "V,V,V" : "V");
        }
        fprintf(to, "  %-26s %s\n%30s", head, o->help, "");
        if (ri.flag) {
            fprintf(to, "default %s", value_of(&def, o, 0) != 0.0 ? "on" : "off");
        } else {
            fputs("default ", to);
            for (unsigned e = 0; e < ri.count; e++) {
                fprintf(to, "%s%g", e ? "," : "", value_of(&def, o, e));
            }
            fputs(", range ", to);
            print_range(to, &ri);
        }
        fprintf(to, "%s%s\n", o->sources[0] ? "; from " : "", o->sources);
    }
}

void armfw_describe_json(FILE *to)
{
    fw_ctrl_cfg_t def;
    fw_ctrl_cfg_default(&def);
    fputs("{\"options\": [\n", to);
    for (unsigned i = 0; i < armfw_option_count; i++) {
        const armfw_option_t *o = &armfw_options[i];
        row_info_t ri;
        info_of(o, &ri);
        fputs("  {\"name\": ", to);
        json_string(to, o->name);
        fprintf(to, ", \"target\": \"%s\", \"%s\": ", o->target == ARMFW_OPT_FIELD ? "field" : "param",
                o->target == ARMFW_OPT_FIELD ? "field" : "param");
        json_string(to, ri.core_name);
        if (o->has_also) {
            fw_param_info_t pi;
            (void)fw_param_info(o->also, &pi);
            fputs(", \"also\": ", to);
            json_string(to, pi.name);
        }
        fprintf(to, ", \"flag\": %s, \"count\": %u, \"per_joint\": %s, \"unit\": ",
                ri.flag ? "true" : "false", ri.count, ri.count == 3u ? "true" : "false");
        json_string(to, ri.unit);
        fprintf(to, ", \"min\": %.12g, \"max\": %.12g, \"default\": ", ri.min, ri.max);
        json_values(to, &def, o, &ri);
        fputs(", \"source\": [", to);
        const char *s = o->sources;
        bool first = true;
        while (*s) {
            const char *bar = strchr(s, '|');
            const size_t len = bar ? (size_t)(bar - s) : strlen(s);
            char one[128];
            snprintf(one, sizeof one, "%.*s", (int)len, s);
            fputs(first ? "" : ", ", to);
            json_string(to, one);
            first = false;
            s += len + (bar ? 1u : 0u);
        }
        fputs("], \"help\": ", to);
        json_string(to, o->help);
        fprintf(to, "}%s\n", i + 1u < armfw_option_count ? "," : "");
    }
    fputs("]}\n", to);
}

void armfw_print_config_json(FILE *to, const fw_ctrl_cfg_t *cfg)
{
    fputs("{", to);
    for (unsigned i = 0; i < armfw_option_count; i++) {
        const armfw_option_t *o = &armfw_options[i];
        row_info_t ri;
        info_of(o, &ri);
        fprintf(to, "%s\n  ", i ? "," : "");
        json_string(to, o->name);
        fputs(": ", to);
        json_values(to, cfg, o, &ri);
    }
    fputs("\n}\n", to);
}

void armfw_print_boot_records(FILE *to, const fw_ctrl_cfg_t *cfg)
{
    for (unsigned id = 0; id < FW_CFG_F_COUNT; id++) {
        fw_cfg_field_info_t fi;
        (void)fw_cfg_field_info(id, &fi);
        for (unsigned e = 0; e < fi.count; e++) {
            int64_t v = fw_cfg_field_get(cfg, id, e);
            if (!fi.is_flag) {
                v = v < fi.min_nano ? fi.min_nano : (v > fi.max_nano ? fi.max_nano : v);
            }
            fprintf(to, "F %s %u %lld\n", fi.name, e, (long long)v);
        }
    }
    for (unsigned id = 0; id < FW_PARAM_COUNT; id++) {
        fw_param_info_t pi;
        (void)fw_param_info(id, &pi);
        for (unsigned j = 0; j < (pi.per_joint ? 3u : 1u); j++) {
            uint32_t v = 0;
            (void)fw_param_get(&cfg->params, (uint8_t)j, (uint8_t)id, &v);
            fprintf(to, "P %s %u %lu\n", pi.name, j, (unsigned long)v);
        }
    }
}
