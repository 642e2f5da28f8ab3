/* tests/csan/edges.c: the int32 edge values of the suites (suite.h). */
#include "suite.h"

#include "fw/fixed.h"

const int32_t csan_edge_i32[] = {
    INT32_MIN, INT32_MIN + 1, (int32_t)-FW_TWO_PI_Q28,
    -FW_PI_Q28 - 1, -FW_PI_Q28, -FW_HALF_PI_Q28, -(1 << 28), -65536, -4096, -1, 0, 1, 4096,
    65536, 1 << 28, FW_HALF_PI_Q28, FW_PI_Q28, FW_PI_Q28 + 1, INT32_MAX - 1, INT32_MAX,
};
