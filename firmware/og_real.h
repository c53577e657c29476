/* og_real.h - the one scalar type of the core and its math functions.
 *
 * og_real is double by default and float when built with -DOG_REAL_FLOAT (make REAL=float), for
 * FPU-only targets. Write literals as OG_R(0.5) so a float build never promotes to double.
 * -DOG_REAL_FIXED (make REAL=fixed: og_real double on the host; the Cortex-M3 image adds
 * -DOG_REAL_FLOAT) runs the servo path in the Q formats of fx.h instead (docs/fixed-point.md);
 * og_real remains the type of everything planned before motion.
 */
#ifndef OG_REAL_H
#define OG_REAL_H

#include <float.h>
#include <math.h>

#ifdef __cplusplus
extern "C" {
#endif

#ifdef OG_REAL_FLOAT
typedef float og_real;
#define OG_REAL_EPS FLT_EPSILON
#ifdef OG_REAL_FIXED
#define OG_REAL_NAME "fixed-float"
#else
#define OG_REAL_NAME "float"
#endif
#define og_sqrt sqrtf
#define og_floor floorf
#define og_fabs fabsf
#define og_sin sinf
#define og_cos cosf
#define og_tanh tanhf
#define og_atan2 atan2f
#define og_fmax fmaxf
#define og_fmin fminf
#define og_copysign copysignf
#else
typedef double og_real;
#define OG_REAL_EPS DBL_EPSILON
#ifdef OG_REAL_FIXED
#define OG_REAL_NAME "fixed"
#else
#define OG_REAL_NAME "double"
#endif
#define og_sqrt sqrt
#define og_floor floor
#define og_fabs fabs
#define og_sin sin
#define og_cos cos
#define og_tanh tanh
#define og_atan2 atan2
#define og_fmax fmax
#define og_fmin fmin
#define og_copysign copysign
#endif

/* A literal in the core's precision. */
#define OG_R(x) ((og_real)(x))

#define OG_PI OG_R(3.14159265358979323846)

/* True when every one of the n values is finite (no NaN, no infinity). */
static inline int og_all_finite(const og_real *v, int n)
{
    for (int i = 0; i < n; i++) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

#ifdef __cplusplus
}
#endif

#endif
