/* og_error.h - error codes of the core and the description of a violated constraint.
 *
 * Actions return OG_OK (0) or one of the negative codes below; nothing else. When a check fails,
 * an og_violation says which constraint, on which axis, the offending value, the limit and by how
 * much it is exceeded, so the caller can print a named error.
 */
#ifndef OG_ERROR_H
#define OG_ERROR_H

#include "og_real.h"

#ifdef __cplusplus
extern "C" {
#endif

enum og_err {
    OG_OK = 0,
    OG_EINVAL = -1,        /* argument not finite or outside its domain (negative time, zero length) */
    OG_EUNREACHABLE = -2,  /* no real solution: a leg cannot reach the point, spheres do not meet */
    OG_EWORKSPACE = -3,    /* Cartesian point outside the workspace cube */
    OG_EJOINTRANGE = -4,   /* joint position outside [q_min, q_max] */
    OG_ETRANSMISSION = -5, /* a singular value of J outside [transmission_min, transmission_max] */
    OG_ESINGULAR = -6,     /* singular configuration: a leg orthogonal to its axis or legs coplanar */
    OG_EJOINTSPEED = -7,   /* joint speed above qd_max */
    OG_EJOINTACCEL = -8,   /* joint acceleration above qdd_max */
    OG_EFORCE = -9,        /* force saturated for longer than the controller's budget */
    OG_EFAULT = -10,       /* controller in its latched fault state: safe-stop output only */
};

/* Which constraint an og_violation describes. */
enum og_constraint {
    OG_CONSTRAINT_NONE = 0,
    OG_CONSTRAINT_FINITE,       /* value: the non-finite input component */
    OG_CONSTRAINT_REACH,        /* value: L^2 - p_j^2 - p_k^2 (m^2), limit 0 */
    OG_CONSTRAINT_WORKSPACE_MIN,/* value: p_axis (m), limit: workspace_min_m[axis] */
    OG_CONSTRAINT_WORKSPACE_MAX,/* value: p_axis (m), limit: workspace_max_m[axis] */
    OG_CONSTRAINT_JOINT_MIN,    /* value: q_axis (m), limit: q_min_m[axis] */
    OG_CONSTRAINT_JOINT_MAX,    /* value: q_axis (m), limit: q_max_m[axis] */
    OG_CONSTRAINT_TRANSMISSION_MIN, /* value: smallest singular value of J, limit: transmission_min */
    OG_CONSTRAINT_TRANSMISSION_MAX, /* value: largest singular value of J, limit: transmission_max */
    OG_CONSTRAINT_SINGULAR,     /* value: |det| or |p_i - q_i| that fell to zero, limit: threshold */
    OG_CONSTRAINT_JOINT_SPEED,  /* value: |qd_axis| (m/s), limit: qd_max_m_s[axis] */
    OG_CONSTRAINT_JOINT_ACCEL,  /* value: |qdd_axis| (m/s^2), limit: qdd_max_m_s2[axis] */
    OG_CONSTRAINT_FORCE,        /* value: saturated time (s), limit: the budget (s) */
    OG_CONSTRAINT_ASSEMBLY,     /* the joint positions admit no platform pose (MGD fails) */
};

/* A violated constraint: what, where and by how much. axis is 0..2 (x, y, z) or -1 when global. */
typedef struct og_violation {
    enum og_constraint constraint;
    int axis;
    og_real value;
    og_real limit;
    og_real excess; /* >= 0: how far value is past limit, in value's unit */
    og_real t_s;    /* time along a trajectory where it happened, 0 for a single pose */
} og_violation;

/* Short English name of an error code ("unreachable", ...); never NULL. */
const char *og_strerror(int err);

/* Short English name of a constraint ("joint range max", ...); never NULL. */
const char *og_constraint_name(enum og_constraint c);

/* Unit of an og_violation's value for that constraint ("m", "m/s", ...); never NULL. */
const char *og_constraint_unit(enum og_constraint c);

/* Fill v (may be NULL) with a violation and return the error code err. */
int og_violation_set(og_violation *v, int err, enum og_constraint c, int axis, og_real value,
                     og_real limit);

#ifdef __cplusplus
}
#endif

#endif
