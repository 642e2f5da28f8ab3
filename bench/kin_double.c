/* kin_double.c: the firmware core's kinematics algorithm in double precision
 * with libm, for the benchmark only (bench/bench_kin.c). Same structure as
 * firmware/core/src/kin.c: FK as the product of the seed's four modified D-H
 * transforms, IK with the four solutions (law of cosines via a = 1 - c,
 * b = 1 + c, atan2 instead of acos), wrapping and the joint-limit check. The
 * header (bench/kin_double.h) is its interface. */
#include "kin_double.h"

#include <math.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static void dh(double d, double theta, double a, double alpha, double T[3][4])
{
    const double ct = cos(theta), st = sin(theta), ca = cos(alpha), sa = sin(alpha);
    T[0][0] = ct;      T[0][1] = -st;     T[0][2] = 0;   T[0][3] = a;
    T[1][0] = st * ca; T[1][1] = ct * ca; T[1][2] = -sa; T[1][3] = -d * sa;
    T[2][0] = st * sa; T[2][1] = ct * sa; T[2][2] = ca;  T[2][3] = d * ca;
}

void kd_fk(const kd_cfg_t *cfg, const double q[3], double p[3])
{
    const double tab[4][4] = { { cfg->l[0], 0, 0, 0 }, { 0, 0, 0, M_PI / 2 },
                               { 0, 0, cfg->l[1], 0 }, { 0, 0, cfg->l[2], 0 } };
    double A[3][4] = { { 1, 0, 0, 0 }, { 0, 1, 0, 0 }, { 0, 0, 1, 0 } };
    int k, i, j;

    for (k = 0; k < 4; k++) {
        double T[3][4], B[3][4];
        dh(tab[k][0], tab[k][1] + (k < 3 ? q[k] : 0.0), tab[k][2], tab[k][3], T);
        for (i = 0; i < 3; i++) {
            for (j = 0; j < 4; j++) {
                B[i][j] = A[i][0] * T[0][j] + A[i][1] * T[1][j] + A[i][2] * T[2][j] +
                          (j == 3 ? A[i][3] : 0.0);
            }
        }
        for (i = 0; i < 3; i++) {
            for (j = 0; j < 4; j++) {
                A[i][j] = B[i][j];
            }
        }
    }
    p[0] = A[0][3];
    p[1] = A[1][3];
    p[2] = A[2][3];
}

static double wrap(double a)
{
    while (a > M_PI) a -= 2 * M_PI;
    while (a <= -M_PI) a += 2 * M_PI;
    return a;
}

int kd_ik(const kd_cfg_t *cfg, const double p[3], double q0_hint, double q[4][3], int within[4])
{
    const double l1 = cfg->l[1], l2 = cfg->l[2];
    const double x = p[0], y = p[1], zr = p[2] - cfg->l[0];
    const double r2 = x * x + y * y, d2 = r2 + zr * zr;
    double a, b, s, c, gamma, beta, alpha, q0, q0m;
    int i, j, any = 0;

    if (d2 > (l1 + l2) * (l1 + l2)) return 1;
    if (d2 < (l1 - l2) * (l1 - l2)) return 2;
    if (p[2] < cfg->z_min) return 4;
    a = ((l1 + l2) * (l1 + l2) - d2) / (2 * l1 * l2);
    b = (d2 - (l1 - l2) * (l1 - l2)) / (2 * l1 * l2);
    a = a < 0 ? 0 : a;
    b = b < 0 ? 0 : b;
    s = sqrt(a * b);
    c = (b - a) / 2;
    gamma = atan2(s, c);
    beta = atan2(l2 * s, l1 + l2 * c);
    if (r2 <= 1e-12) {
        q0 = q0m = q0_hint;
        alpha = atan2(zr, 0.0);
    } else {
        q0 = atan2(y, x);
        q0m = wrap(q0 + M_PI);
        alpha = atan2(zr, sqrt(r2));
    }
    q[0][0] = q0; q[0][1] = wrap(alpha + beta); q[0][2] = -gamma;
    q[1][0] = q0; q[1][1] = wrap(alpha - beta); q[1][2] = gamma;
    for (i = 0; i < 2; i++) {
        q[i + 2][0] = q0m;
        q[i + 2][1] = wrap(M_PI - q[i][1]);
        q[i + 2][2] = -q[i][2];
    }
    for (i = 0; i < 4; i++) {
        within[i] = 1;
        for (j = 0; j < 3; j++) {
            if (q[i][j] < cfg->q_min[j] || q[i][j] > cfg->q_max[j]) within[i] = 0;
        }
        any |= within[i];
    }
    return any ? 0 : 3;
}
