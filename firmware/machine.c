/* machine.c - default machine model and its consistency check. */
#include "machine.h"

#include "og_error.h"

#include <stddef.h>

void og_machine_defaults(og_machine *m)
{
    const og_real l = OG_R(0.775);
    const og_real ws_lo = -l / og_sqrt(OG_R(6.0)); /* -0.3164 m */
    const og_real ws_hi = l / og_sqrt(OG_R(18.0)); /*  0.1827 m */

    m->leg_length_m = l;
    m->transmission_min = OG_R(0.5);
    m->transmission_max = OG_R(2.0);
    m->platform_mass_kg = OG_R(20.0);
    m->coulomb_smooth_m_s = OG_R(1e-4);
    m->rated_force_n = OG_R(1500.0);
    m->force_max_permille = OG_R(3000.0);
    m->encoder_inc_per_m = OG_R(960000.0);
    m->servo_period_s = OG_R(1e-3);
    for (int i = 0; i < 3; i++) {
        m->workspace_min_m[i] = ws_lo;
        m->workspace_max_m[i] = ws_hi;
        /* The cube spans q in [L/sqrt(6), L + L/sqrt(18)] = [0.316, 0.958] m; the range allows
         * a 10 mm overtravel on each side so the cube is the binding limit. */
        m->q_min_m[i] = OG_R(0.306);
        m->q_max_m[i] = OG_R(0.968);
        m->carriage_mass_kg[i] = OG_R(15.0);
        m->leg_mass_kg[i] = OG_R(4.0);
        m->gravity_m_s2[i] = OG_R(0.0);
        m->viscous_n_s_m[i] = OG_R(40.0);
        m->coulomb_n[i] = OG_R(30.0);
        m->qd_max_m_s[i] = OG_R(1.2);
        m->qdd_max_m_s2[i] = OG_R(17.0);
    }
    m->gravity_m_s2[2] = OG_R(-9.81);
}

og_real og_machine_force_limit_n(const og_machine *m)
{
    return m->rated_force_n * m->force_max_permille / OG_R(1000.0);
}

/* Record the first bad field and fail. */
static int bad(const char **field, const char *name)
{
    if (field != NULL) {
        *field = name;
    }
    return OG_EINVAL;
}

int og_machine_validate(const og_machine *m, const char **field)
{
    const og_real l = m->leg_length_m;

    if (!(l > 0)) {
        return bad(field, "leg_length_m");
    }
    for (int i = 0; i < 3; i++) {
        if (!(m->workspace_min_m[i] < m->workspace_max_m[i])) {
            return bad(field, "workspace_min_m");
        }
        /* Every point of the cube must be reachable: |p_j|, |p_k| < L / sqrt(2). */
        og_real far = og_fmax(og_fabs(m->workspace_min_m[i]), og_fabs(m->workspace_max_m[i]));
        if (!(far * og_sqrt(OG_R(2.0)) < l)) {
            return bad(field, "workspace_max_m");
        }
        if (!(m->q_min_m[i] > 0 && m->q_min_m[i] < m->q_max_m[i])) {
            return bad(field, "q_min_m");
        }
        if (!(m->carriage_mass_kg[i] > 0)) {
            return bad(field, "carriage_mass_kg");
        }
        if (!(m->leg_mass_kg[i] >= 0)) {
            return bad(field, "leg_mass_kg");
        }
        if (!(m->viscous_n_s_m[i] >= 0)) {
            return bad(field, "viscous_n_s_m");
        }
        if (!(m->coulomb_n[i] >= 0)) {
            return bad(field, "coulomb_n");
        }
        if (!(m->qd_max_m_s[i] > 0)) {
            return bad(field, "qd_max_m_s");
        }
        if (!(m->qdd_max_m_s2[i] > 0)) {
            return bad(field, "qdd_max_m_s2");
        }
        if (!isfinite(m->gravity_m_s2[i])) {
            return bad(field, "gravity_m_s2");
        }
    }
    if (!(m->transmission_min > 0 && m->transmission_min < m->transmission_max)) {
        return bad(field, "transmission_min");
    }
    if (!(m->platform_mass_kg > 0)) {
        return bad(field, "platform_mass_kg");
    }
    if (!(m->coulomb_smooth_m_s > 0)) {
        return bad(field, "coulomb_smooth_m_s");
    }
    if (!(m->rated_force_n > 0)) {
        return bad(field, "rated_force_n");
    }
    if (!(m->force_max_permille > 0 && m->force_max_permille <= OG_R(32767.0))) {
        return bad(field, "force_max_permille");
    }
    if (!(m->encoder_inc_per_m > 0)) {
        return bad(field, "encoder_inc_per_m");
    }
    if (!(m->servo_period_s > 0)) {
        return bad(field, "servo_period_s");
    }
    return OG_OK;
}
