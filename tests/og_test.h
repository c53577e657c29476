/* og_test.h - shared helpers of the cmocka tests: tolerances per build, near-equality asserts,
 * a deterministic random generator and random workspace points. */
#ifndef OG_TEST_H
#define OG_TEST_H

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include "firmware/machine.h"
#include "firmware/og_real.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Tolerance for the double build d, for the float build f. The fixed build (og_real double, the
 * servo path in Q formats: positions to 1.9 nm, velocities 15 nm/s, accelerations 1 um/s^2,
 * forces 15 uN) takes the float one: every quantity of the fixed servo path is at least as fine
 * as float's there; its own accuracy is what tests/firmware/test_fx*.c measure. */
#if defined(OG_REAL_FLOAT) || defined(OG_REAL_FIXED)
#define OG_TOL(d, f) (f)
#else
#define OG_TOL(d, f) (d)
#endif

/* Fail the test when |actual - expected| > tol, printing both values and the expression. */
void og_test_assert_near(double actual, double expected, double tol, const char *expr,
                         const char *file, int line);
#define assert_near(actual, expected, tol)                                                      \
    og_test_assert_near((double)(actual), (double)(expected), (double)(tol), #actual, __FILE__, \
                        __LINE__)

/* Fail when |actual - expected| > rel * max(|expected|, floor). */
void og_test_assert_rel(double actual, double expected, double rel, double floor,
                        const char *expr, const char *file, int line);
#define assert_rel(actual, expected, rel, floor)                                              \
    og_test_assert_rel((double)(actual), (double)(expected), (double)(rel), (double)(floor), \
                       #actual, __FILE__, __LINE__)

/* Deterministic generator (splitmix64) so every run tests the same points. */
typedef struct og_rng {
    uint64_t state;
} og_rng;

void og_rng_seed(og_rng *r, uint64_t seed);
double og_rng_uniform(og_rng *r, double lo, double hi);

/* The rigid-body plant equal to m's model: advance x = (q (m), qd (m/s)) by dt_s under the
 * constant joint forces f_n (N), substeps RK4 steps of og_dyn_direct (fails the test when the
 * model refuses the state). */
void og_test_plant_advance(const og_machine *m, double x[6], const og_real f_n[3], double dt_s,
                           int substeps);

/* A point uniformly drawn in the workspace cube of m, shrunk by margin_m on every side. */
void og_test_random_pose(og_rng *r, const og_machine *m, double margin_m, og_real p_m[3]);

#ifdef __cplusplus
}
#endif

#endif
