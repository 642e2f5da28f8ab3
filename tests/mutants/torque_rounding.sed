# file: firmware/core/src/proto.c
# One constant changed: the torque's rounding to the wire's 0.1 N*m, at three quarters of a step, not half.
s/^    const int64_t v = ((int64_t)nm_q16 \* 10 + (nm_q16 >= 0 ? 32768 : -32768)) \/ 65536;$/    const int64_t v = ((int64_t)nm_q16 * 10 + (nm_q16 >= 0 ? 16384 : -16384)) \/ 65536;/
