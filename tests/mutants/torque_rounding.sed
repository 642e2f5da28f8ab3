# file: firmware/core/src/pid.c
# One constant changed: the torque's Q44 -> Q16 rounding adds a quarter LSB, not a half.
s/^    return (int32_t)((out + ((int64_t)1 << 27)) >> 28);$/    return (int32_t)((out + ((int64_t)1 << 26)) >> 28);/
