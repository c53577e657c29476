/* profile.h - where og_app_cycle's instructions go: the functions it calls are wrapped at link
 * time (-Wl,--wrap=og_mot_step_ff,...: the mcu-split image of mk/mcu.mk) and each wrapper adds the
 * instructions of its call to og_prof_insn[part]; a wrapped call nested in another one is counted
 * in the outer one only. main reads and clears the counts every servo period. A wrapper costs
 * about 20 instructions of its own, inside the cycle's count. */
#ifndef OG_MCU_PROFILE_H
#define OG_MCU_PROFILE_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

enum og_prof_part {
    OG_PROF_MOTION = 0, /* og_mot_step_ff: the desired state and the feedforward */
    OG_PROF_SERVO,      /* og_servo_cycle: feedback, supervision, computed torque */
    OG_PROF_CIA402,     /* og_cia402_step, three drives */
    OG_PROF_RPDO,       /* og_co_send_rpdos */
    OG_PROF_MGD,        /* og_kin_mgd called by the cycle itself (the measured pose) */
    OG_PROF_PARTS
};

extern uint32_t og_prof_insn[OG_PROF_PARTS];

/* JSON key of a part ("motion_step", ...). */
const char *og_prof_part_name(enum og_prof_part p);

#ifdef __cplusplus
}
#endif

#endif
