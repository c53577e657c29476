/* og_test.c - shared helpers of the cmocka tests. */
#include "og_test.h"

#include "firmware/dynamics.h"

#include <math.h>
#include <stdio.h>

void og_test_assert_near(double actual, double expected, double tol, const char *expr,
                         const char *file, int line)
{
    if (!(fabs(actual - expected) <= tol)) {
        print_error("%s = %.17g, expected %.17g within %.3g (off by %.3g)\n", expr, actual,
                    expected, tol, fabs(actual - expected));
        _fail(file, line);
    }
}

void og_test_assert_rel(double actual, double expected, double rel, double floor,
                        const char *expr, const char *file, int line)
{
    double scale = fmax(fabs(expected), floor);
    if (!(fabs(actual - expected) <= rel * scale)) {
        print_error("%s = %.17g, expected %.17g within relative %.3g (relative error %.3g)\n",
                    expr, actual, expected, rel, fabs(actual - expected) / scale);
        _fail(file, line);
    }
}

void og_rng_seed(og_rng *r, uint64_t seed)
{
    r->state = seed;
}

double og_rng_uniform(og_rng *r, double lo, double hi)
{
    uint64_t z = (r->state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return lo + (hi - lo) * ((double)(z >> 11) * 0x1.0p-53);
}

void og_test_random_pose(og_rng *r, const og_machine *m, double margin_m, og_real p_m[3])
{
    for (int i = 0; i < 3; i++) {
        p_m[i] = (og_real)og_rng_uniform(r, (double)m->workspace_min_m[i] + margin_m,
                                         (double)m->workspace_max_m[i] - margin_m);
    }
}

/* dx/dt of the plant state x under the forces f. */
static void plant_rhs(const og_machine *m, const double x[6], const og_real f[3], double dx[6])
{
    og_real q[3], qd[3], qdd[3];
    for (int i = 0; i < 3; i++) {
        q[i] = (og_real)x[i];
        qd[i] = (og_real)x[3 + i];
    }
    assert_int_equal(og_dyn_direct(m, q, qd, f, qdd), OG_OK);
    for (int i = 0; i < 3; i++) {
        dx[i] = x[3 + i];
        dx[3 + i] = (double)qdd[i];
    }
}

void og_test_plant_advance(const og_machine *m, double x[6], const og_real f_n[3], double dt_s,
                           int substeps)
{
    const double h = dt_s / substeps;
    double k1[6], k2[6], k3[6], k4[6], y[6];
    for (int n = 0; n < substeps; n++) {
        plant_rhs(m, x, f_n, k1);
        for (int i = 0; i < 6; i++) {
            y[i] = x[i] + 0.5 * h * k1[i];
        }
        plant_rhs(m, y, f_n, k2);
        for (int i = 0; i < 6; i++) {
            y[i] = x[i] + 0.5 * h * k2[i];
        }
        plant_rhs(m, y, f_n, k3);
        for (int i = 0; i < 6; i++) {
            y[i] = x[i] + h * k3[i];
        }
        plant_rhs(m, y, f_n, k4);
        for (int i = 0; i < 6; i++) {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}
