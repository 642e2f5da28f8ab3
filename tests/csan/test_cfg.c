/*
 * tests/csan/test_cfg.c: the configuration (fw/ctrl_cfg.h): the default
 * passes its own check, each refused field has a reason, the nano-SI setter
 * and conversions at their extremes; and misuse is FW_ASSERT.
 * This program's FW_ASSERT handler lives here, beside the one test that
 * expects it to fire.
 */
#include <setjmp.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fw/assert.h"
#include "fw/ctrl_cfg.h"
#include "fw/params.h"
#include "suite.h"

/* FW_ASSERT lands here (this definition replaces the core's trap): back to
 * the test that expected it, or a failed run if none did. */
static jmp_buf g_assert_jump;
static bool g_assert_armed;
static const char *g_assert_what;

_Noreturn void fw_assert_failed(const char *file, int line, const char *what)
{
    g_assert_what = what;
    if (g_assert_armed) {
        g_assert_armed = false;
        longjmp(g_assert_jump, 1);
    }
    printf("# FW_ASSERT at %s:%d: %s\n", file, line, what);
    fflush(stdout);
    abort();
}

static bool has_problem(const fw_cfg_problem_t *p, unsigned n, const char *field, int joint)
{
    for (unsigned k = 0; k < n; k++) {
        if (strcmp(p[k].field, field) == 0 && p[k].joint == joint && p[k].reason[0] != '\0') {
            return true;
        }
    }
    return false;
}

void test_cfg_default_and_check(void)
{
    fw_ctrl_cfg_t cfg;
    fw_ctrl_cfg_default(&cfg);
    fw_cfg_problem_t p[8];
    TH_CHECK(fw_ctrl_cfg_check(&cfg, p, 8) == 0u);
    /* the stack's configuration: every watchdog on */
    TH_CHECK(cfg.encoder_jump_rad_q28 > 0 && cfg.following_error_ms > 0 && cfg.saturation_ms > 0 &&
              cfg.host_timeout_ms > 0 && cfg.joint_limit_margin_rad_q28 > 0);
    fw_ctrl_cfg_t bad = cfg;
    bad.rate_hz = 0;                                   /* would divide by zero */
    unsigned n = fw_ctrl_cfg_check(&bad, p, 8);
    TH_CHECK(n >= 1u && has_problem(p, n < 8u ? n : 8u, "rate_hz", -1));
    bad = cfg;
    bad.status_hz = 0;
    n = fw_ctrl_cfg_check(&bad, p, 8);
    TH_CHECK(n == 1u && has_problem(p, 1, "status_hz", -1));
    bad = cfg;
    bad.rate_hz = 100;
    bad.status_hz = 101;
    TH_CHECK(fw_ctrl_cfg_check(&bad, p, 8) == 1u && has_problem(p, 1, "status_hz", -1) &&
              strcmp(p[0].reason, "above rate_hz") == 0);
    bad = cfg;
    bad.params.pid[1].p_q16 = FW_GAIN_MAX_Q16 + 1;     /* a boot gain: PARAM_SET's range */
    TH_CHECK(fw_ctrl_cfg_check(&bad, p, 8) == 1u && has_problem(p, 1, "p", 1));
    bad = cfg;
    bad.params.pid[2].i_clamp_nm_q16 = bad.params.pid[2].effort_nm_q16 + 1;
    /* one rule (i_clamp <= effort_limit), broken from both sides */
    TH_CHECK(fw_ctrl_cfg_check(&bad, p, 8) == 2u && has_problem(p, 2, "i_clamp", 2) &&
             has_problem(p, 2, "effort_limit", 2));
    bad = cfg;
    bad.kin.q_min_rad_q28[2] = bad.kin.q_max_rad_q28[2] + 1;
    TH_CHECK(fw_ctrl_cfg_check(&bad, p, 8) == 1u && has_problem(p, 1, "joint_min", 2));
    bad = cfg;
    bad.kin.l_m_q24[1] = 0;
    TH_CHECK(fw_ctrl_cfg_check(&bad, p, 8) == 1u && has_problem(p, 1, "links", 1));
    /* a reason for each rejected field, all counted even beyond max */
    bad = cfg;
    bad.rate_hz = 0;
    bad.settle_ticks = 0;
    bad.encoder_stale_limit = 0;
    n = fw_ctrl_cfg_check(&bad, p, 1);
    TH_CHECK(n == 4u);   /* rate_hz, settle_ticks, encoder_stale; status_hz above rate_hz */
    /* the nano-SI setter refuses out of range and leaves the field alone */
    bad = cfg;
    TH_CHECK(!fw_cfg_field_set(&bad, FW_CFG_F_RATE_HZ, 0, 0) && bad.rate_hz == cfg.rate_hz);
    TH_CHECK(fw_cfg_field_set(&bad, FW_CFG_F_RATE_HZ, 0, 500000000000LL) && bad.rate_hz == 500u);
    TH_CHECK(!fw_cfg_field_set(&bad, FW_CFG_F_COUNT, 0, 0) &&
              !fw_cfg_field_set(&bad, FW_CFG_F_LINKS, 3, 0));
    TH_CHECK(fw_cfg_field_get(&cfg, FW_CFG_F_STATUS_HZ, 0) == 10000000000LL);
    TH_CHECK(fw_nano_to_q(INT64_MAX, 30, 9) == INT64_MAX &&
              fw_nano_to_q(INT64_MIN, 30, 9) == INT64_MIN);
    TH_CHECK(fw_q_to_nano(INT64_MIN, 0, 0) == INT64_MIN &&
              fw_nano_to_q(-1500000000LL, 1, 0) == -3);

    /* misuse is FW_ASSERT: a controller on a refused configuration */
    static fw_ctrl_t c;
    bad = cfg;
    bad.rate_hz = 0;
    g_assert_what = NULL;
    g_assert_armed = true;
    if (setjmp(g_assert_jump) == 0) {
        fw_ctrl_init(&bad, &c);
        TH_CHECK(false, "fw_ctrl_init accepted rate_hz 0");
    }
    TH_CHECK(!g_assert_armed && g_assert_what != NULL);
    fw_ctrl_init(&cfg, &c);
    fw_outbox_t out;
    memset(&out, 0, sizeof out);
    g_assert_what = NULL;
    g_assert_armed = true;
    if (setjmp(g_assert_jump) == 0) {
        fw_ctrl_on_frame(&cfg, &c, NULL, &out);
        TH_CHECK(false, "fw_ctrl_on_frame accepted a NULL frame");
    }
    TH_CHECK(!g_assert_armed && g_assert_what != NULL);
    g_assert_armed = false;
}
