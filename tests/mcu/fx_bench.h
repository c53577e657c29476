/* fx_bench.h - instructions per servo period of the fixed-point servo path (issue 17) on the MCU
 * images, on its own: the app's cycle is not integer-only yet (its motion supervisor and logs use
 * og_real), so the integer path is timed apart from it, per period, as the fixed build's servo
 * cycle runs it (docs/mcu.md, "The fixed-point servo path"):
 *
 *   per period k of the thesis circle (compiled once, og_fx_traj_compile, before timing):
 *   og_fx_traj_sample at t_k + K T, kept (the reference at t_k is the one taken K periods
 *   before), and the feedforward at t_k + feedforward_lead_periods T interpolated from the
 *   samples at t_k + (K - 2) T, (K - 1) T, K T (og_fx_sample_interp_joint), as motion.c's
 *   og_mot_step_ff_fx keeps and interpolates them (K = 2 for the lead of 1.5 periods; the
 *   first K are taken before the first period, as og_mot_start keeps them; where the newest
 *   is past the path's end, the feedforward sampled at its lead); og_fx_drive_inc_to_len and og_fx_drive_inc_s_to_vel of the three encoder
 *   feedbacks; og_fx_ctl_step (MGD, J, the dynamic terms, friction, the law, the torque
 *   conversion).
 *
 * No plant: the feedback of period k is the previous period's desired joint state in encoder
 * increments (increments/s), the position plus a small deterministic offset (-3..3 increments),
 * so the law works on a non-zero error. og_mcu_fx_bench_period is the timed function (check-image
 * --entry og_mcu_fx_bench_period --no-soft-float: no soft-float or soft-double helper and no libm
 * function reachable from it); og_mcu_fx_bench_parts times the pieces of the same period apart
 * (the finer split). Runs in thread mode after the controller's run (tests/mcu/main.c), on its
 * own state: the controller's figures do not change, not even by the counter's phase. */
#ifndef OG_MCU_FX_BENCH_H
#define OG_MCU_FX_BENCH_H

#include <stdint.h>

#include "firmware/machine.h"
#include "firmware/og_text.h"
#include "firmware/servo.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Build the fixed models from m and the servo configuration c (host side, og_real), compile the
 * thesis circle, then time every period of it. Returns "" or what failed (the models or the path
 * refused, a step that did not return OG_OK: the figures would not be the law's). */
const char *og_mcu_fx_bench_run(const og_machine *m, const og_servo_config *c);

/* Append the figures as one JSON object ({"periods": ..., "insn_per_period_mean": ...}). */
void og_mcu_fx_bench_json(og_sbuf *b);

#ifdef __cplusplus
}
#endif

#endif
