/* Rotation and translation kernels on row-major double[16]. */
#ifndef NINPOS_POS_ROTATIONS_H
#define NINPOS_POS_ROTATIONS_H
#include <math.h>

static inline void pos_about_axis(double* out16, const double* unit_axis3, double angle) {
    double x = unit_axis3[0], y = unit_axis3[1], z = unit_axis3[2];
    double c = cos(angle), s = sin(angle), C = 1.0 - c;
    out16[0] = c + x * x * C; out16[1] = x * y * C - z * s; out16[2] = x * z * C + y * s; out16[3] = 0.0;
    out16[4] = y * x * C + z * s; out16[5] = c + y * y * C; out16[6] = y * z * C - x * s; out16[7] = 0.0;
    out16[8] = z * x * C - y * s; out16[9] = z * y * C + x * s; out16[10] = c + z * z * C; out16[11] = 0.0;
    out16[12] = 0.0; out16[13] = 0.0; out16[14] = 0.0; out16[15] = 1.0;
}

static inline void pos_translation(double* out16, const double* t3) {
    int i;
    for (i = 0; i < 16; i++) out16[i] = 0.0;
    out16[0] = out16[5] = out16[10] = out16[15] = 1.0;
    out16[3] = t3[0]; out16[7] = t3[1]; out16[11] = t3[2];
}
#endif
