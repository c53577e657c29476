/* og_error.c - names of error codes and constraints. */
#include "og_error.h"

#include <stddef.h>

const char *og_strerror(int err)
{
    switch (err) {
    case OG_OK:
        return "ok";
    case OG_EINVAL:
        return "invalid argument";
    case OG_EUNREACHABLE:
        return "unreachable";
    case OG_EWORKSPACE:
        return "outside the workspace";
    case OG_EJOINTRANGE:
        return "joint out of range";
    case OG_ETRANSMISSION:
        return "transmission factor out of range";
    case OG_ESINGULAR:
        return "singular configuration";
    case OG_EJOINTSPEED:
        return "joint speed limit exceeded";
    case OG_EJOINTACCEL:
        return "joint acceleration limit exceeded";
    case OG_EFORCE:
        return "force saturated beyond its time budget";
    case OG_EFAULT:
        return "controller faulted";
    default:
        return "unknown error";
    }
}

const char *og_constraint_name(enum og_constraint c)
{
    static const char *const names[] = {
        [OG_CONSTRAINT_NONE] = "none",
        [OG_CONSTRAINT_FINITE] = "finite value",
        [OG_CONSTRAINT_REACH] = "leg reach",
        [OG_CONSTRAINT_WORKSPACE_MIN] = "workspace min",
        [OG_CONSTRAINT_WORKSPACE_MAX] = "workspace max",
        [OG_CONSTRAINT_JOINT_MIN] = "joint range min",
        [OG_CONSTRAINT_JOINT_MAX] = "joint range max",
        [OG_CONSTRAINT_TRANSMISSION_MIN] = "transmission factor min",
        [OG_CONSTRAINT_TRANSMISSION_MAX] = "transmission factor max",
        [OG_CONSTRAINT_SINGULAR] = "singularity",
        [OG_CONSTRAINT_JOINT_SPEED] = "joint speed",
        [OG_CONSTRAINT_JOINT_ACCEL] = "joint acceleration",
        [OG_CONSTRAINT_FORCE] = "force saturation time",
        [OG_CONSTRAINT_ASSEMBLY] = "no platform pose for these joints",
    };
    /* One unsigned test covers both ends: a negative value (int-sized enums) wraps far above
     * the table, and with -fshort-enums (arm-none-eabi's default) the enum is unsigned already,
     * where a "< 0" test would be always false (-Wtype-limits). */
    const unsigned idx = (unsigned)c;
    if (idx >= sizeof(names) / sizeof(names[0]) || names[idx] == NULL) {
        return "unknown constraint";
    }
    return names[idx];
}

const char *og_constraint_unit(enum og_constraint c)
{
    switch (c) {
    case OG_CONSTRAINT_REACH:
        return "m^2";
    case OG_CONSTRAINT_WORKSPACE_MIN:
    case OG_CONSTRAINT_WORKSPACE_MAX:
    case OG_CONSTRAINT_JOINT_MIN:
    case OG_CONSTRAINT_JOINT_MAX:
        return "m";
    case OG_CONSTRAINT_JOINT_SPEED:
        return "m/s";
    case OG_CONSTRAINT_JOINT_ACCEL:
        return "m/s^2";
    case OG_CONSTRAINT_FORCE:
        return "s";
    default:
        return "";
    }
}

int og_violation_set(og_violation *v, int err, enum og_constraint c, int axis, og_real value,
                     og_real limit)
{
    if (v != NULL) {
        og_real d = value - limit;
        v->constraint = c;
        v->axis = axis;
        v->value = value;
        v->limit = limit;
        v->excess = d < 0 ? -d : d;
        v->t_s = 0;
    }
    return err;
}
