/* machine.h - the constant machine model: geometry, limits, masses, friction, drive.
 *
 * One og_machine describes the Orthoglide the controller believes it drives. The Linux side fills
 * it from config/orthoglide.ini; the core only reads it. Defaults are those of DESIGN.md §3.
 * Axis i (0 = x, 1 = y, 2 = z): carriage at q_i e_i, leg of length L to the platform point p.
 */
#ifndef OG_MACHINE_H
#define OG_MACHINE_H

#include "og_real.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct og_machine {
    /* geometry */
    og_real leg_length_m;       /* L, carriage joint to platform joint */
    og_real workspace_min_m[3]; /* workspace cube, lower corner (m) */
    og_real workspace_max_m[3]; /* workspace cube, upper corner (m) */
    og_real q_min_m[3];         /* joint range, lower end (m) */
    og_real q_max_m[3];         /* joint range, upper end (m) */
    og_real transmission_min;   /* smallest allowed singular value of J = dp/dq */
    og_real transmission_max;   /* largest allowed singular value of J */

    /* dynamics */
    og_real carriage_mass_kg[3]; /* equivalent moving mass of each actuator carriage */
    og_real leg_mass_kg[3];      /* mass of each parallelogram leg (two uniform bars) */
    og_real platform_mass_kg;    /* platform and spindle */
    og_real gravity_m_s2[3];     /* gravity vector in the base frame */
    og_real viscous_n_s_m[3];    /* viscous friction coefficient per joint */
    og_real coulomb_n[3];        /* Coulomb (dry) friction force per joint */
    og_real coulomb_smooth_m_s;  /* velocity scale of the smooth sign, tanh(v / scale) */

    /* joint limits used by the minimum-time law */
    og_real qd_max_m_s[3];   /* joint speed limit */
    og_real qdd_max_m_s2[3]; /* joint acceleration limit */

    /* drives */
    og_real rated_force_n;      /* force at 1000 permille */
    og_real force_max_permille; /* drive limit, permille of rated */
    og_real encoder_inc_per_m;  /* encoder resolution */

    /* servo */
    og_real servo_period_s; /* control period */
} og_machine;

/* Fill m with the defaults of DESIGN.md §3 (industrial Orthoglide, L = 0.775 m). */
void og_machine_defaults(og_machine *m);

/* Drive force limit (N) = rated_force_n * force_max_permille / 1000. */
og_real og_machine_force_limit_n(const og_machine *m);

/* Check cross-field consistency of m (ranges ordered, masses positive, cube reachable).
 * Returns OG_OK, or OG_EINVAL with *field (may be NULL) set to the name of the first bad field. */
int og_machine_validate(const og_machine *m, const char **field);

#ifdef __cplusplus
}
#endif

#endif
