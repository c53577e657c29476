/* cia402.h - the CiA 402 drive state machine seen from the master (docs/canopen.md).
 *
 * Per drive, once per cycle: og_cia402_step takes the last statusword (0x6041) and mode display
 * (0x6061) received, the supervisor's request and the time, and returns the controlword (0x6040)
 * to send, with whether it changed (RPDO2 is sent on change).
 *   ENABLE      Switch on disabled -> shutdown 0x06 -> Ready to switch on -> switch on 0x07 ->
 *               Switched on -> enable operation 0x0F (only when the mode display is cfg->mode) ->
 *               Operation enabled; "ready" (torque may be applied) when enabled in that mode.
 *   QUICK_STOP  quick stop 0x02 in every state (Operation enabled -> Quick stop active).
 *   DISABLE     Operation enabled -> disable operation 0x07 (the drive stops with its 0x605C
 *               option) -> Switched on -> disable voltage 0x00 -> Switch on disabled.
 *   FAULT_RESET in Fault: a rising edge of bit 7 (one step 0x80 after a step without bit 7,
 *               then 0x00 again; repeated every reset_retry_us while the drive stays in Fault);
 *               in the other states the DISABLE path. Clears the latch when the drive reaches
 *               Switch on disabled (EV_RESET); ENABLE then starts the sequence afresh.
 * Fault events latch (og_cia402.latched): entering Fault reaction active or Fault, leaving
 * Operation enabled without being told to, the mode display leaving cfg->mode while enabled, a
 * statusword matching no state. While latched, ENABLE is refused: the controlword is quick stop
 * 0x02 (stop and stay stopped, whatever the state) until a FAULT_RESET request clears the latch.
 * Nothing re-enables by itself after a fault (DESIGN §8).
 */
#ifndef OG_CIA402_H
#define OG_CIA402_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* States of the CiA 402 power drive system (statusword masks 0x4F / 0x6F). */
enum og_cia402_state {
    OG_CIA402_UNKNOWN = 0,            /* matches no pattern (never a valid drive state) */
    OG_CIA402_NOT_READY_TO_SWITCH_ON, /* xxxx xxxx x0xx 0000 */
    OG_CIA402_SWITCH_ON_DISABLED,     /* xxxx xxxx x1xx 0000 */
    OG_CIA402_READY_TO_SWITCH_ON,     /* xxxx xxxx x01x 0001 */
    OG_CIA402_SWITCHED_ON,            /* xxxx xxxx x01x 0011 */
    OG_CIA402_OPERATION_ENABLED,      /* xxxx xxxx x01x 0111 */
    OG_CIA402_QUICK_STOP_ACTIVE,      /* xxxx xxxx x00x 0111 */
    OG_CIA402_FAULT_REACTION_ACTIVE,  /* xxxx xxxx x0xx 1111 */
    OG_CIA402_FAULT,                  /* xxxx xxxx x0xx 1000 */
};

/* What the supervisor wants from the drive. */
enum og_cia402_request {
    OG_CIA402_REQ_DISABLE = 0,
    OG_CIA402_REQ_ENABLE,
    OG_CIA402_REQ_QUICK_STOP,
    OG_CIA402_REQ_FAULT_RESET,
};

/* Controlword commands (bits 0..3 and 7). */
#define OG_CIA402_CW_DISABLE_VOLTAGE 0x0000u
#define OG_CIA402_CW_QUICK_STOP 0x0002u
#define OG_CIA402_CW_SHUTDOWN 0x0006u
#define OG_CIA402_CW_SWITCH_ON 0x0007u
#define OG_CIA402_CW_DISABLE_OPERATION 0x0007u
#define OG_CIA402_CW_ENABLE_OPERATION 0x000Fu
#define OG_CIA402_CW_FAULT_RESET 0x0080u

/* Statusword bits. */
#define OG_CIA402_SW_READY_TO_SWITCH_ON 0x0001u
#define OG_CIA402_SW_SWITCHED_ON 0x0002u
#define OG_CIA402_SW_OPERATION_ENABLED 0x0004u
#define OG_CIA402_SW_FAULT 0x0008u
#define OG_CIA402_SW_VOLTAGE_ENABLED 0x0010u
#define OG_CIA402_SW_QUICK_STOP 0x0020u
#define OG_CIA402_SW_SWITCH_ON_DISABLED 0x0040u
#define OG_CIA402_SW_WARNING 0x0080u
#define OG_CIA402_SW_REMOTE 0x0200u
#define OG_CIA402_SW_TARGET_REACHED 0x0400u
#define OG_CIA402_SW_INTERNAL_LIMIT 0x0800u

/* Modes of operation (0x6060 / 0x6061). */
#define OG_CIA402_MODE_CST 10

/* Events of one step (og_cia402_out.events); the LATCHING ones set og_cia402.latched. */
#define OG_CIA402_EV_READY 0x01u   /* became ready: Operation enabled in cfg->mode */
#define OG_CIA402_EV_LEFT_OE 0x02u /* left Operation enabled while enable operation was sent */
#define OG_CIA402_EV_FAULT 0x04u   /* entered Fault reaction active or Fault */
#define OG_CIA402_EV_MODE 0x08u    /* mode display != cfg->mode while Operation enabled */
#define OG_CIA402_EV_INVALID 0x10u /* statusword matches no state */
#define OG_CIA402_EV_TIMEOUT 0x20u /* no progress toward the request within cfg->timeout_us */
#define OG_CIA402_EV_RESET 0x40u   /* a FAULT_RESET cleared the latch */
#define OG_CIA402_EV_LATCHING                                                                \
    (OG_CIA402_EV_LEFT_OE | OG_CIA402_EV_FAULT | OG_CIA402_EV_MODE | OG_CIA402_EV_INVALID)

/* Per-drive configuration (constant). */
typedef struct og_cia402_cfg {
    int8_t mode;             /* required mode display before enabling (10 = CST) */
    uint32_t timeout_us;     /* a request not reached in this time raises EV_TIMEOUT (500 ms) */
    uint32_t reset_retry_us; /* repeat the fault-reset edge after this while in Fault (100 ms) */
} og_cia402_cfg;

/* Per-drive state; initialise with og_cia402_init. Fields are read-only for callers. */
typedef struct og_cia402 {
    bool started;                 /* a step has run */
    enum og_cia402_state state;   /* decoded at the last step */
    uint16_t controlword;         /* returned by the last step */
    enum og_cia402_request req;   /* request of the last step */
    bool ready;                   /* last step: Operation enabled in cfg->mode, not latched */
    bool latched;                 /* a latching event happened: ENABLE refused until reset */
    uint32_t latched_events;      /* which latching events (OG_CIA402_EV_*) */
    uint32_t t_progress_us;       /* last change of state or request */
    bool timeout_reported;        /* EV_TIMEOUT raised since t_progress_us */
    bool reset_pulsed;            /* a reset edge was sent for the current FAULT_RESET request */
    enum og_cia402_request eff;   /* effective request of the last step (ENABLE while latched
                                     acts as QUICK_STOP) */
    uint32_t t_reset_us;          /* when */
} og_cia402;

/* Result of one step. */
typedef struct og_cia402_out {
    uint16_t controlword;       /* to send in 0x6040 */
    bool changed;               /* differs from the previous step (first step: true) */
    enum og_cia402_state state; /* decoded from the statusword */
    bool ready;                 /* torque may be applied */
    bool mode_ok;               /* mode display == cfg->mode */
    bool latched;
    uint32_t events;            /* OG_CIA402_EV_* raised by this step */
} og_cia402_out;

/* Fill c with the defaults: mode 10 (CST), timeout 500 ms, reset retry 100 ms. */
void og_cia402_cfg_defaults(og_cia402_cfg *c);

/* Reset s (nothing seen, nothing latched) at now_us. */
void og_cia402_init(og_cia402 *s, uint32_t now_us);

/* State encoded by a statusword (masks 0x4F and 0x6F), OG_CIA402_UNKNOWN when none matches. */
enum og_cia402_state og_cia402_decode(uint16_t statusword);

/* Short English name of a state ("operation enabled", ...); never NULL. */
const char *og_cia402_state_name(enum og_cia402_state st);

/* True when the statusword's remote bit (9) is set: the drive obeys the controlword. */
bool og_cia402_remote(uint16_t statusword);

/* One cycle: decode statusword, raise and latch events, compute the controlword toward req.
 * mode_display is 0x6061; now_us the time (wrapping). out must not be NULL.
 * Returns the controlword (also out->controlword). */
uint16_t og_cia402_step(const og_cia402_cfg *cfg, og_cia402 *s, uint16_t statusword,
                        int8_t mode_display, enum og_cia402_request req, uint32_t now_us,
                        og_cia402_out *out);

#ifdef __cplusplus
}
#endif

#endif
