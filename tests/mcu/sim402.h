/* sim402.h - three simulated CiA 402 drives inside the MCU image (nodes 1, 2, 3 = x, y, z): they
 * talk to the controller through og_co_frame buffers as og-plant does on a bus, with one
 * rigid-body joint per axis behind each drive.
 *
 * CANopen: boot-up after NMT reset communication or reset node; NMT start, stop, pre-operational;
 * heartbeat at the 0x1017 period; an SDO server answering expedited downloads (values kept in a
 * small object table; 0x1006, 0x1017, 0x1801:03, 0x6040, 0x6060 and 0x6072 act) and expedited
 * uploads; PDOs as og_co_cfg_defaults maps them (taken as given, whatever the mapping writes say):
 * RPDO1 0x200+n target torque (applied at the next SYNC), RPDO2 0x300+n controlword, TPDO1
 * 0x180+n position and velocity on every SYNC, TPDO2 0x280+n statusword and mode display on
 * change with the 0x1801:03 inhibit time (and once on entering operational). Not simulated: EMCY,
 * the drives' consumer of the master's heartbeat (0x1016) and the 0x6007 reaction.
 *
 * CiA 402: the state machine driven by the controlword (shutdown, switch on, enable operation,
 * disable operation, disable voltage, quick stop, fault reset), statusword with the remote bit.
 *
 * Joint (one per axis, from the machine model at the isotropic pose, where J = I): mass
 * m_c + m_p + 5/3 m_leg (the diagonal of A(q) there), gravity (m_c + m_p + 2 m_leg) g_i (G(q)
 * there), viscous and smooth Coulomb friction as the model's; force = torque permille x rated
 * force / 1000 in Operation enabled, else the brake holds the joint. Integrated over one 0x1006
 * period per SYNC (10 semi-implicit Euler sub-steps), position in nm (int32 + a float fraction),
 * reported in increments at the machine's encoder resolution. Starts at the isotropic pose.
 */
#ifndef OG_SIM402_H
#define OG_SIM402_H

#include <stdbool.h>
#include <stdint.h>

#include "firmware/canopen.h"
#include "firmware/cia402.h"
#include "firmware/machine.h"

#ifdef __cplusplus
extern "C" {
#endif

#define OG_SIM402_AXES 3
#define OG_SIM402_OBJECTS 40 /* objects kept per drive (the configuration script writes 26) */

/* One object written by SDO. */
typedef struct og_sim402_object {
    uint16_t index;
    uint8_t sub;
    uint8_t size;
    uint32_t value;
} og_sim402_object;

/* One drive and its joint. */
typedef struct og_sim402_axis {
    uint8_t node;
    bool powered_up;              /* a boot-up was sent (NMT state valid) */
    uint8_t nmt;                  /* OG_CO_STATE_PREOP, _OPERATIONAL, _STOPPED */
    enum og_cia402_state ds;      /* CiA 402 state */
    uint16_t controlword;         /* last received */
    uint32_t period_us;           /* 0x1006 */
    uint16_t hb_ms;               /* 0x1017 */
    uint16_t tpdo2_inhibit_100us; /* 0x1801:03 */
    int8_t mode;                  /* 0x6060, shown in 0x6061 */
    uint16_t max_torque_permille; /* 0x6072 */
    uint32_t t_hb_us;
    bool tpdo2_sent;
    uint16_t tpdo2_statusword;
    int8_t tpdo2_mode;
    uint32_t t_tpdo2_us;
    int16_t torque_rx_permille; /* RPDO1 received since the last SYNC */
    og_sim402_object od[OG_SIM402_OBJECTS];
    uint8_t n_od;
    /* joint */
    float mass_kg;
    float gravity_n;
    float viscous_n_s_m;
    float coulomb_n;
    float coulomb_smooth_m_s;
    float force_n; /* applied over the current period */
    int32_t q_nm;
    float q_frac_nm;
    float qd_m_s;
    uint32_t syncs;
} og_sim402_axis;

typedef struct og_sim402 {
    og_sim402_axis ax[OG_SIM402_AXES];
    float rated_force_n;
    int32_t inc_per_m;
    uint32_t sdo_aborts; /* requests answered with an abort */
} og_sim402;

/* Drives powered but silent until an NMT reset; joints at the isotropic pose (q = L) at rest. */
void og_sim402_init(og_sim402 *s, const og_machine *m);

/* One frame from the controller at now_us; answers are appended to out. */
void og_sim402_rx(og_sim402 *s, const og_co_frame *f, uint32_t now_us, og_co_tx *out);

/* Time step: heartbeats, TPDO2 held back by its inhibit time. */
void og_sim402_tick(og_sim402 *s, uint32_t now_us, og_co_tx *out);

/* Statusword of a drive's state (remote bit set). */
uint16_t og_sim402_statusword(enum og_cia402_state ds);

#ifdef __cplusplus
}
#endif

#endif
