# file: firmware/core/src/pid.c
# The PID's D term dropped from the sum.
s/^                      + d_term$/                      + 0 * d_term/
