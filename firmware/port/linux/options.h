/*
 * options.h: armfw's command line, driven by the option table that
 * scripts/gen_fw_config.py generates from firmware/options.toml into
 * build/gen/armfw_options.c.
 *
 * A row names an option and the core field (fw/ctrl_cfg.h) or parameter
 * (fw/params.h) it sets; units, ranges and defaults are the core's, so
 * --help, --describe-config and the checks here all print and apply the
 * firmware's own limits. Values are read as SI decimals, converted once to
 * nano-SI (the core does the rest) and set through the core's setters: a
 * field through fw_cfg_field_set(), a parameter through fw_param_set(), the
 * same setter and range check PARAM_SET uses. Floating point is allowed
 * here: this is the port.
 */
#ifndef ARMFW_OPTIONS_H
#define ARMFW_OPTIONS_H

#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>

#include "fw/ctrl_cfg.h"
#include "fw/params.h"

typedef enum { ARMFW_OPT_FIELD, ARMFW_OPT_PARAM } armfw_opt_target_t;

typedef struct {
    const char *name;     /* --name */
    uint8_t     target;   /* armfw_opt_target_t */
    uint8_t     id;       /* fw_cfg_field_t or fw_param_t */
    bool        has_also; /* also sets parameter `also` to the same value */
    uint8_t     also;
    const char *sources;  /* "configs/ sources|...", "" if none (see options.toml) */
    const char *help;
} armfw_option_t;

/* build/gen/armfw_options.c */
extern const armfw_option_t armfw_options[];
extern const unsigned armfw_option_count;

typedef enum {
    ARMFW_RUN,            /* run the controller */
    ARMFW_HELP,           /* --help: usage on stdout */
    ARMFW_DESCRIBE,       /* --describe-config [--json]: the option table */
    ARMFW_PRINT,          /* --print-config: the configuration the options give */
    ARMFW_PRINT_RECORDS   /* --print-boot-records: the same as exact integer records */
} armfw_action_t;

typedef struct {
    armfw_action_t action;
    const char *can_spec;  /* --can SPEC (required to run) */
    bool allow_real_network;
    bool quiet;
    bool json;
    const char *stats_json; /* --stats-json FILE: the run's timing at exit (benchmarks) */
    int ready_fd;           /* --ready-fd FD: "ready\n" once the link is open (0: none) */
} armfw_args_t;

/* Parses argv: *cfg starts as fw_ctrl_cfg_default() and gets every option
 * given (the last of a repeated one), fields first, then parameters, in the
 * table's order; then fw_ctrl_cfg_check(). Returns 0, or 2 after one line
 * per problem on stderr ("armfw: --rate: ..."). */
int armfw_parse(int argc, char **argv, fw_ctrl_cfg_t *cfg, armfw_args_t *args);

/* Usage, with each option's unit, range, default and source. */
void armfw_usage(FILE *to);

/* The table as JSON: {"options": [{"name", "target" ("field"/"param"),
 * "field"/"param" (its core name), "also", "flag", "count", "per_joint",
 * "unit", "min", "max", "default" (a list, SI), "source" (a list), "help"}]}. */
void armfw_describe_json(FILE *to);

/* The configuration in SI, one JSON member per option: {"rate": [1000], ...}. */
void armfw_print_config_json(FILE *to, const fw_ctrl_cfg_t *cfg);

/* The configuration as exact integers, for a target without floating point
 * (the M4 image, firmware/port/m4/bootrec.h, which defines the format): one
 * line per field element, "F <field> <elem> <nano-SI>", in the field table's
 * order, then one per parameter and joint, "P <param> <joint> <Q16>", in the
 * parameter table's (joint 0 only for a parameter not per joint). A field's
 * value is clamped to its range (the Q format can round a stored edge value
 * just outside it in nano-SI; the clamped value stores the same). */
void armfw_print_boot_records(FILE *to, const fw_ctrl_cfg_t *cfg);

#endif /* ARMFW_OPTIONS_H */
