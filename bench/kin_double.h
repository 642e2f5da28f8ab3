/*
 * bench/kin_double.h: the firmware core's kinematics in double precision
 * with libm (bench/kin_double.c), the benchmark's reference for the
 * fixed-point core (bench/bench_kin.c). Lengths in m, angles in rad.
 */
#ifndef KIN_DOUBLE_H
#define KIN_DOUBLE_H

/* The model, as fw_kin_cfg_t (fw/kin.h) in doubles. */
typedef struct {
    double l[3];                /* link lengths, m */
    double q_min[3], q_max[3];  /* joint limits, rad */
    double z_min;               /* the floor, m */
} kd_cfg_t;

/* Forward kinematics: the end point p (m) of joints q (rad). */
void kd_fk(const kd_cfg_t *cfg, const double q[3], double p[3]);

/* Inverse kinematics of p (m): the four solutions q (rad; q0_hint is the
 * base angle when p is on the axis), within[i] 1 when solution i is within
 * the joint limits. Returns 0 (some solution within the limits), 1 (beyond
 * the outer shell), 2 (inside the inner shell), 3 (none within the limits)
 * or 4 (below the floor), as fw_kin_reason_t. */
int kd_ik(const kd_cfg_t *cfg, const double p[3], double q0_hint, double q[4][3], int within[4]);

#endif /* KIN_DOUBLE_H */
