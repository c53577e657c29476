/* og_sim_c.h - C entry to the offline closed loop (og_sim.hpp), for og-bench. */
#ifndef OG_SIM_C_H
#define OG_SIM_C_H

#include <stddef.h>

#include "hal/linux/og_config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Run the closed loop of cfg on its thesis path against the nominal plant for duration_s
 * seconds, without a log. *max_joint_error_m (may be NULL) gets the run's figure.
 * Returns 0, or -1 with the reason in err (err_len bytes). */
int og_sim_thesis_run(const og_config *cfg, double duration_s, double *max_joint_error_m,
                      char *err, size_t err_len);

#ifdef __cplusplus
}
#endif

#endif
