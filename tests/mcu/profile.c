/* profile.c - link-time wrappers that count the instructions of the calls og_app_cycle makes
 * (profile.h). */
#include "profile.h"

#include "firmware/canopen.h"
#include "firmware/cia402.h"
#include "firmware/kinematics.h"
#include "firmware/motion.h"
#include "firmware/servo.h"
#include "hal/mcu/insn.h"

uint32_t og_prof_insn[OG_PROF_PARTS];
static unsigned depth; /* wrapped calls in progress */

#ifdef OG_MCU_CANARY_DOUBLE
/* A deliberate double inside the cycle (the canary image of mcu-test): mcu-check must name it. */
volatile double og_prof_canary;
#endif
#ifdef OG_MCU_CANARY_FLOAT
/* The fixed image's canaries: a deliberate double inside its cycle (in the fixed servo cycle's
 * wrapper; the image's check refuses soft double) and a float in the fixed servo path's bench
 * (tests/mcu/fx_bench.c; that path's check refuses soft float too): each check must name its. */
volatile double og_prof_canary_fx;
#endif

/* The real functions (the linker's names for the wrapped symbols) and their wrappers. */
int __real_og_mot_step_ff(og_mot *mo, const og_machine *m, og_real dt_s, og_real lead_s,
                          og_traj_sample *d, og_traj_sample *ff);
int __wrap_og_mot_step_ff(og_mot *mo, const og_machine *m, og_real dt_s, og_real lead_s,
                          og_traj_sample *d, og_traj_sample *ff);
int __real_og_servo_cycle(const og_machine *m, const og_servo_config *c, og_servo_state *s,
                          const og_traj_sample *d, const og_traj_sample *ff,
                          const og_servo_feedback *fb, og_real t_s, og_real dt_s,
                          og_servo_command *cmd);
int __wrap_og_servo_cycle(const og_machine *m, const og_servo_config *c, og_servo_state *s,
                          const og_traj_sample *d, const og_traj_sample *ff,
                          const og_servo_feedback *fb, og_real t_s, og_real dt_s,
                          og_servo_command *cmd);
uint16_t __real_og_cia402_step(const og_cia402_cfg *cfg, og_cia402 *s, uint16_t statusword,
                               int8_t mode_display, enum og_cia402_request req, uint32_t now_us,
                               og_cia402_out *out);
uint16_t __wrap_og_cia402_step(const og_cia402_cfg *cfg, og_cia402 *s, uint16_t statusword,
                               int8_t mode_display, enum og_cia402_request req, uint32_t now_us,
                               og_cia402_out *out);
int __real_og_co_send_rpdos(const og_co_cfg *cfg, og_co_master *m, uint32_t now_us,
                            const int16_t *torque_permille, const uint16_t *controlword,
                            og_co_tx *tx);
int __wrap_og_co_send_rpdos(const og_co_cfg *cfg, og_co_master *m, uint32_t now_us,
                            const int16_t *torque_permille, const uint16_t *controlword,
                            og_co_tx *tx);
int __real_og_kin_mgd(const og_machine *m, const og_real q_m[3], og_real p_m[3]);
int __wrap_og_kin_mgd(const og_machine *m, const og_real q_m[3], og_real p_m[3]);

/* Keys of the JSON line. */
const char *og_prof_part_name(enum og_prof_part p)
{
    static const char *const names[OG_PROF_PARTS] = {"motion_step", "servo_cycle", "cia402", "rpdo",
                                                     "pose_mgd"};
    return (unsigned)p < OG_PROF_PARTS ? names[p] : "?";
}

/* Start of a wrapped call: the stamp, and whether this call is the outermost. */
static uint32_t enter(void)
{
    depth++;
    return og_mcu_insn_stamp();
}

/* End of a wrapped call: counted when it was the outermost. */
static void leave(enum og_prof_part p, uint32_t stamp)
{
    const uint32_t n = og_mcu_insn_since(stamp);
    if (--depth == 0) {
        og_prof_insn[p] += n;
    }
}

/* Each wrapper: count the real function's call into its part. The motion step with its
 * feedforward (the desired state and the lead's). */
int __wrap_og_mot_step_ff(og_mot *mo, const og_machine *m, og_real dt_s, og_real lead_s,
                          og_traj_sample *d, og_traj_sample *ff)
{
    const uint32_t t = enter();
    const int r = __real_og_mot_step_ff(mo, m, dt_s, lead_s, d, ff);
    leave(OG_PROF_MOTION, t);
    return r;
}

/* The servo cycle (feedback, supervision, computed torque). */
int __wrap_og_servo_cycle(const og_machine *m, const og_servo_config *c, og_servo_state *s,
                          const og_traj_sample *d, const og_traj_sample *ff,
                          const og_servo_feedback *fb, og_real t_s, og_real dt_s,
                          og_servo_command *cmd)
{
    const uint32_t t = enter();
#ifdef OG_MCU_CANARY_DOUBLE
    og_prof_canary = og_prof_canary * 0.5 + (double)t_s;
#endif
    const int r = __real_og_servo_cycle(m, c, s, d, ff, fb, t_s, dt_s, cmd);
    leave(OG_PROF_SERVO, t);
    return r;
}

#ifdef OG_REAL_FIXED
/* The fixed build's motion step with its feedforward, on the supervisor's integer clock. */
int __real_og_mot_step_ff_fx(og_mot *mo, og_fx_time dt, og_fx_time lead, og_traj_sample *d,
                             og_traj_sample *ff);
int __wrap_og_mot_step_ff_fx(og_mot *mo, og_fx_time dt, og_fx_time lead, og_traj_sample *d,
                             og_traj_sample *ff);
int __wrap_og_mot_step_ff_fx(og_mot *mo, og_fx_time dt, og_fx_time lead, og_traj_sample *d,
                             og_traj_sample *ff)
{
    const uint32_t t = enter();
    const int r = __real_og_mot_step_ff_fx(mo, dt, lead, d, ff);
    leave(OG_PROF_MOTION, t);
    return r;
}

/* The fixed build's servo cycle, which the controller calls with its fixed-point samples. */
int __real_og_servo_cycle_fx(const og_machine *m, const og_servo_config *c, og_servo_state *s,
                             const og_traj_sample *d, const og_traj_sample *ff,
                             const og_fx_sample *d_fx, const og_fx_sample *ff_fx,
                             const og_servo_feedback *fb, og_fx_time t_fx, uint32_t period_us,
                             og_servo_command *cmd);
int __wrap_og_servo_cycle_fx(const og_machine *m, const og_servo_config *c, og_servo_state *s,
                             const og_traj_sample *d, const og_traj_sample *ff,
                             const og_fx_sample *d_fx, const og_fx_sample *ff_fx,
                             const og_servo_feedback *fb, og_fx_time t_fx, uint32_t period_us,
                             og_servo_command *cmd);
int __wrap_og_servo_cycle_fx(const og_machine *m, const og_servo_config *c, og_servo_state *s,
                             const og_traj_sample *d, const og_traj_sample *ff,
                             const og_fx_sample *d_fx, const og_fx_sample *ff_fx,
                             const og_servo_feedback *fb, og_fx_time t_fx, uint32_t period_us,
                             og_servo_command *cmd)
{
    const uint32_t t = enter();
#ifdef OG_MCU_CANARY_FLOAT
    og_prof_canary_fx = og_prof_canary_fx * 0.5 + (double)period_us;
#endif
    const int r = __real_og_servo_cycle_fx(m, c, s, d, ff, d_fx, ff_fx, fb, t_fx, period_us, cmd);
    leave(OG_PROF_SERVO, t);
    return r;
}
#endif

/* One drive's CiA 402 step. */
uint16_t __wrap_og_cia402_step(const og_cia402_cfg *cfg, og_cia402 *s, uint16_t statusword,
                               int8_t mode_display, enum og_cia402_request req, uint32_t now_us,
                               og_cia402_out *out)
{
    const uint32_t t = enter();
    const uint16_t r = __real_og_cia402_step(cfg, s, statusword, mode_display, req, now_us, out);
    leave(OG_PROF_CIA402, t);
    return r;
}

/* The RPDOs of every drive. */
int __wrap_og_co_send_rpdos(const og_co_cfg *cfg, og_co_master *m, uint32_t now_us,
                            const int16_t *torque_permille, const uint16_t *controlword,
                            og_co_tx *tx)
{
    const uint32_t t = enter();
    const int r = __real_og_co_send_rpdos(cfg, m, now_us, torque_permille, controlword, tx);
    leave(OG_PROF_RPDO, t);
    return r;
}

/* The MGD, counted only when called by the cycle itself. */
int __wrap_og_kin_mgd(const og_machine *m, const og_real q_m[3], og_real p_m[3])
{
    const uint32_t t = enter();
    const int r = __real_og_kin_mgd(m, q_m, p_m);
    leave(OG_PROF_MGD, t);
    return r;
}
