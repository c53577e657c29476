/* app.h - the machine controller: the CANopen master of three CiA 402 drives in cyclic
 * synchronous torque and everything it decides, as a non-blocking state machine that a port
 * (hal/linux, hal/mcu) steps. Frames and time in, frames and MDI replies out; no clock is read,
 * nothing blocks, nothing is allocated.
 *
 * Phases: BOOT (NMT reset communication, boot-ups awaited) -> CONFIGURE (every drive by SDO, then
 * NMT start) -> ENABLE (CiA 402 enable, a drive left in Fault or Quick stop reset first; the pose
 * found is held) -> APPROACH (joint-space move to the start of the plan) -> HOLD -> RUN (the path,
 * the program, then MDI) -> STOP (quick stop, then disable) -> DONE (NMT pre-operational sent).
 * Any fault latches a quick stop of every drive in the cycle it is seen (servo.h). With
 * halt_on_fault (an MDI session), a fault or an error ends in HALTED instead of DONE: the MDI
 * request 'reset' then starts again from BOOT once the fault's cause is gone (docs/controller.md).
 *
 * The port's loop, once per wake-up (og_app_next_wake_us):
 *   for every received frame: og_app_rx();  og_app_tick()  -> frames out;
 *   if it returned OG_APP_SYNC_SENT: receive (og_app_rx) until og_app_feedback_complete() or the
 *   port's TPDO wait ends, then og_app_cycle() -> frames out (RPDOs);
 *   og_app_background() (planning, outside the servo's time);
 *   MDI lines: og_app_mdi() (the port answers '?' with og_app_status()), og_app_mdi_reply().
 * Time is the port's monotonic clock in microseconds (uint32_t, wraps); phase times are counted
 * in servo cycles.
 */
#ifndef OG_APP_H
#define OG_APP_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "canopen.h"
#include "cia402.h"
#include "machine.h"
#include "mdi.h"
#include "motion.h"
#include "og_real.h"
#include "planner.h"
#include "servo.h"
#include "trajectory.h"

#ifdef __cplusplus
extern "C" {
#endif

#define OG_APP_AXES 3
#define OG_APP_REPLIES 8 /* MDI replies queued between two og_app_mdi_reply calls */

enum og_app_phase {
    OG_APP_BOOT = 0,  /* NMT reset communication sent, boot-ups awaited */
    OG_APP_CONFIGURE, /* SDO configuration scripts running */
    OG_APP_ENABLE,    /* drives being enabled; the pose found is held */
    OG_APP_APPROACH,  /* joint-space move to the start of the plan */
    OG_APP_HOLD,      /* held at the start */
    OG_APP_RUN,       /* the path, the program, MDI */
    OG_APP_STOP,      /* quick stop, then disable */
    OG_APP_HALTED,    /* after a fault or an error, with halt_on_fault: drives disabled, MDI
                         served, waiting for the 'reset' request */
    OG_APP_DONE,      /* ended: exit_code, error */
};

/* Flags returned by og_app_tick. */
#define OG_APP_SYNC_SENT 1u /* a SYNC went out: collect the TPDOs, then og_app_cycle */

/* Constant parameters of a run. og_app_params_defaults fills them from the machine. */
typedef struct og_app_params {
    og_co_cfg co;                  /* validated CANopen set-up (og_co_cfg_validate) */
    og_servo_config servo;         /* control gains and supervision limits */
    og_cia402_cfg cia402;
    const og_plan *plan;           /* run after the approach (path or program); NULL: MDI from
                                      where the machine is */
    bool path_mode;                /* the plan is a path held until duration_cycles, cut short
                                      by a stop request (og-firmware --path) */
    bool mdi;                      /* serve MDI after the plan (or from the start) */
    bool halt_on_fault;            /* a fault or error ends in HALTED (MDI 'reset'), not DONE */
    uint32_t duration_cycles;      /* RUN lasts this long (a program ended is held); 0: a
                                      program ends hold_cycles after its end */
    uint32_t boot_timeout_us;      /* boot-ups awaited this long (5 s) */
    uint32_t configure_timeout_us; /* SDO configuration of all drives (5 s) */
    uint32_t enable_timeout_cycles; /* Operation enabled reached within (5 s) */
    uint32_t hold_cycles;          /* hold before and after the approach, after a program (0.5 s) */
    uint32_t stop_cycles;          /* quick stop this long, then disable as long (0.3 s) */
    uint32_t settle_timeout_cycles; /* an MDI move not in position after this: error (2 s) */
    uint16_t overrun_fault_periods; /* skipped SYNC periods in one wake-up that are a fault (3) */
    og_real approach_slowdown;     /* the approach takes this many times its minimum time (2) */
    og_real start_tol_m;           /* the approach ends this close to the plan's start (10 um) */
    og_real in_position_m;         /* MDI "ok" once every joint is this close (10 um) */
    og_real in_position_m_s;       /* ... and slower than this (1 mm/s) */
    og_check_options mdi_check;    /* the pre-check of MDI lines */
    og_gcode_setup gcode;          /* the interpreter's work offsets, tools, spindle (MDI) */
} og_app_params;

/* A queued MDI reply. */
typedef struct og_app_reply {
    int client;
    char text[OG_MDI_REPLY_MAX];
} og_app_reply;

/* The controller's state. Read-only for ports, except through the functions below. */
/* What og_app_start refused (og_app_refusal_name words it). */
enum og_app_refusal {
    OG_APP_REFUSED_NONE = 0,
    OG_APP_REFUSED_CANOPEN,        /* p->co not valid (og_co_cfg_validate) */
    OG_APP_REFUSED_PERIOD,         /* the servo period not positive */
    OG_APP_REFUSED_TPDO1,          /* no TPDO1 among p->co's PDOs */
    OG_APP_REFUSED_FX_CLOCK,       /* fixed build: period or lead outside the integer clock */
    OG_APP_REFUSED_FX_IN_POSITION, /* fixed build: in-position tolerances outside their formats */
};

typedef struct og_app {
    enum og_app_phase phase;
    uint32_t phase_cycles;         /* cycles since the phase began */
    uint32_t t_phase_us;           /* when BOOT/CONFIGURE began (now_us) */
    uint32_t cycles;               /* servo cycles run (og_app_cycle calls) */
    uint32_t run_cycles;           /* ... of them in RUN */
    uint32_t skipped_syncs;        /* SYNC periods skipped by late wake-ups */
    uint32_t sync_skipped_seen;    /* m.sync_skipped at the last tick */
    uint16_t skipped_now;          /* periods skipped by the last tick */
    int32_t lag_us;                /* how late the last tick came after the SYNC's due time */
    og_co_master m;
    og_cia402 c4[OG_APP_AXES];
    uint16_t controlword[OG_APP_AXES];
    og_servo_state ss;
    og_mot mo;
    og_mdi md;
    og_plan approach;
    og_plan_entry approach_st[2];
    int tpdo1_slot;                /* index of TPDO1 (position, velocity) in co.pdo */
    /* inputs from the port */
    bool stop_requested;
    int stop_value;
    bool bus_fault;
    int bus_state;
    /* this cycle's result, for the port's log and figures */
    enum og_app_phase cycle_phase; /* the phase the last cycle ran in (before sequencing) */
    uint32_t cycle_phase_cycles;   /* ... and its phase_cycles then */
    bool have_hold;                /* the first complete feedback arrived: a pose is held */
    og_real hold_q_m[3];           /* ... these joints */
    bool approach_pending;         /* the approach from it waits for og_app_background */
    bool all_ready;                /* every drive in Operation enabled */
    bool enabled;                  /* all_ready was reached once */
    uint32_t enabled_cycle;        /* og_app_cycle count when it was */
    og_servo_feedback fb;
    og_traj_sample d;              /* desired state */
    og_traj_sample ff;             /* ... feedforward_lead_periods later (og_mot_lead) */
#ifdef OG_REAL_FIXED
    /* The fixed build's cycle keeps d, ff, cmd and p_m in the fixed formats only (their og_real
     * fields as they were: og_app_view gives them filled). */
    og_fx_time period_fx;          /* the servo period and the feedforward's lead for the */
    og_fx_time lead_fx;            /* ... supervisor's integer clock (og_mot_step_fx) */
    uint32_t period_us;            /* the period for og_servo_cycle_fx (og_servo_period_us) */
    og_fx_len in_position_fx;      /* in_position_m, in_position_m_s */
    og_fx_vel in_position_v_fx;
    og_fx_len p_fx[3];             /* p_m */
#endif
    og_gcode_aux aux;              /* spindle, coolant, tool of what runs (or ran last) */
    og_servo_command cmd;          /* measured state, forces, torque */
    og_real p_m[3];                /* MGD of the measured joints */
    og_cia402_out c4out[OG_APP_AXES];
    /* run sequencing */
    bool stop_asked;               /* a program cut short by the duration: stop asked */
    int32_t run_end_cycle;         /* phase_cycles when the program ended, -1 not yet */
    uint32_t settle_cycles;        /* an MDI move waiting to be in position */
    bool mdi_faulted;              /* pending MDI requests were answered with the fault */
    bool plan_dropped;             /* after a reset: the plan is not resumed, MDI only */
    int reset_client;              /* who waits for the answer of a reset, -1 none */
    uint32_t resets;               /* resets started */
    /* MDI replies waiting for the port */
    og_app_reply reply[OG_APP_REPLIES];
    uint8_t n_reply;
    /* end */
    int exit_code;                 /* 0 completed, 1 fault or error */
    char error[200];               /* why it ended with exit code 1 ("" otherwise) */
    enum og_app_refusal refused;   /* what og_app_start refused (OG_APP_REFUSED_NONE) */
} og_app;

/* The status of the '?' MDI request: the port formats it. */
typedef struct og_app_status {
    const char *state;             /* motion supervisor state name */
    const char *phase;             /* "enabling", "approach", "hold", "run", "stopping", "done" */
    int line;                      /* program line or MDI request running, 0 none */
    og_real p_m[3], q_m[3];        /* measured pose and joints */
    int32_t position_inc[3];       /* raw drive positions */
    og_real following_error_m[3];  /* desired - measured joints */
    const char *fault;             /* "" or the latched fault's name */
    uint32_t cycles;
    const og_gcode_aux *aux;       /* spindle, coolant, tool (external: the operator's or the
                                      PLC's to run) */
} og_app_status;

/* Defaults for machine m: og_co_cfg_defaults with m's period and torque limit, the servo from
 * og_servo_config_defaults(m, omega_rad_s, sat_budget_s), the phase times above at m's period,
 * no plan, no MDI. */
void og_app_params_defaults(const og_machine *m, og_real omega_rad_s, og_real sat_budget_s,
                            og_app_params *p);

/* What og_app_start refused, in words (never NULL): for the port's message. */
const char *og_app_refusal_name(enum og_app_refusal r);

/* Start a run at now_us: NMT reset communication to every drive into tx. Returns OG_OK,
 * OG_EINVAL (p->co invalid, no TPDO1 in p->co, a period not positive; in the fixed build a
 * period or lead outside its clock, in-position tolerances outside their formats: a->refused
 * says which) or OG_CO_ETXFULL. */
int og_app_start(const og_machine *m, const og_app_params *p, og_app *a, uint32_t now_us,
                 og_co_tx *tx);

/* Dispatch one received frame at now_us (answers, e.g. SDO, go to tx). */
void og_app_rx(const og_app_params *p, og_app *a, const og_co_frame *f, uint32_t now_us,
               og_co_tx *tx);

/* A stop request from outside (signal, operator button) with a value for the record: RUN and
 * every phase before it end with a quick stop; in BOOT and CONFIGURE the run ends at once. */
void og_app_request_stop(og_app *a, int value);

/* The CAN controller's state from the port: error passive or bus-off is a fault (state is the
 * port's code, kept for the record); false clears the input (the fault stays latched). */
void og_app_set_bus_fault(og_app *a, bool fault, int state);

/* Time step at now_us, at every wake-up: boot and configuration timeouts, the SDO scripts, SYNC
 * when due (og_co_tick). Returns OG_APP_SYNC_SENT when a SYNC went out (then og_app_cycle
 * follows in this period), 0 otherwise. */
unsigned og_app_tick(const og_machine *m, const og_app_params *p, og_app *a, uint32_t now_us,
                     og_co_tx *tx);

/* True when every drive's TPDO1 for the last SYNC is in (a drive whose TPDO is latched missing
 * is not waited for): the port may stop waiting. */
bool og_app_feedback_complete(const og_app_params *p, const og_app *a);

/* The servo cycle after a SYNC, at now_us: feedback, CiA 402 state machines, supervision, the
 * motion supervisor, computed torque, RPDOs into tx, MDI answers, phase sequencing. */
void og_app_cycle(const og_machine *m, const og_app_params *p, og_app *a, uint32_t now_us,
                  og_co_tx *tx);

/* When the port should wake next (now_us-relative decisions are the port's): the next SYNC's due
 * time in the cycle phases, or now_us + one period before them. */
uint32_t og_app_next_wake_us(const og_app_params *p, const og_app *a, uint32_t now_us);

/* Work that may take long and must stay out of the servo's time (planning the approach from
 * the pose held: a pre-check of every sample, 10^6-10^7 instructions): call after og_app_cycle,
 * outside the cycle's context (an MCU's main loop, not its servo interrupt). Returns true when
 * it did something. ENABLE waits for it before the approach starts. */
bool og_app_background(const og_machine *m, const og_app_params *p, og_app *a);

/* One MDI request line (len bytes, no '\n', not '?') from client (>= 0): handled now or queued
 * for a later reply; replies go to the queue read by og_app_mdi_reply. Lines over
 * OG_MDI_LINE_MAX are refused. 'reset' (blanks around it allowed) in HALTED starts again from
 * BOOT once nothing shows the cause any more (bus-off, a drive without heartbeat, a stop
 * request): "ok" once the drives are enabled again and the pose where the machine stands is
 * held, or "error: reset refused: ..." / "error: reset failed: ..." with the reason. now_us is
 * the port's clock; a reset's NMT command goes to tx. */
void og_app_mdi(const og_machine *m, const og_app_params *p, og_app *a, int client,
                const char *line, size_t len, uint32_t now_us, og_co_tx *tx);

/* Pop the oldest queued MDI reply: returns 1 and fills *client and text (n bytes), 0 if none. */
int og_app_mdi_reply(og_app *a, int *client, char *text, size_t n);

/* The last cycle's desired state, measured state and pose (a->d, a->cmd, a->p_m) with their
 * og_real fields filled, into the caller's copies (each may be NULL): the fixed build's cycle
 * keeps them in the fixed formats only; elsewhere plain copies. */
void og_app_view(const og_app *a, og_traj_sample *d, og_servo_command *cmd, og_real p_m[3]);

/* The status for '?', from the last cycle. */
void og_app_status_get(const og_app *a, og_app_status *st);

/* True in the phases that run one servo cycle per SYNC (ENABLE .. STOP): the port sleeps to
 * og_app_next_wake_us; before them it handles frames as they come until then. */
bool og_app_cyclic(const og_app *a);

/* True once the run has ended (DONE). */
bool og_app_done(const og_app *a);

/* Name of a phase ("enabling", ...); never NULL. */
const char *og_app_phase_name(enum og_app_phase ph);

#ifdef __cplusplus
}
#endif

#endif
