/* drive.h - conversions between SI values and the CiA 402 drive units on the wire.
 *
 * Target torque 0x6071 and torque actual 0x6077: INT16 permille of the rated force.
 * Position actual 0x6064 and home offset 0x607C: INT32 encoder increments.
 * Velocity actual 0x606C: INT32 increments per second.
 * Every conversion to an integer rounds to nearest and saturates at the type's (or the drive's)
 * limit, reporting the saturation; non-finite input saturates toward its sign (NaN gives 0 and
 * counts as saturated).
 */
#ifndef OG_DRIVE_H
#define OG_DRIVE_H

#include <stdbool.h>
#include <stdint.h>

#include "machine.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Force (N) to target torque (permille of rated_force_n), clamped to +-force_max_permille.
 * *saturated (may be NULL) is set true when the value was clamped or not finite. */
int16_t og_drive_force_to_permille(const og_machine *m, og_real force_n, bool *saturated);

/* Target or actual torque (permille) to force (N). */
og_real og_drive_permille_to_force_n(const og_machine *m, int16_t permille);

/* Joint position (m) to encoder increments, clamped to INT32. *saturated may be NULL. */
int32_t og_drive_m_to_inc(const og_machine *m, og_real q_m, bool *saturated);

/* Encoder increments to joint position (m). */
og_real og_drive_inc_to_m(const og_machine *m, int32_t inc);

/* Joint velocity (m/s) to increments per second, clamped to INT32. *saturated may be NULL. */
int32_t og_drive_m_s_to_inc_s(const og_machine *m, og_real qd_m_s, bool *saturated);

/* Increments per second to joint velocity (m/s). */
og_real og_drive_inc_s_to_m_s(const og_machine *m, int32_t inc_s);

#ifdef __cplusplus
}
#endif

#endif
