/* app.c - the machine controller as a non-blocking state machine (app.h). */
#include "app.h"

#include <string.h>

#include "drive.h"
#include "kinematics.h"
#include "og_error.h"
#include "og_text.h"

static const char *const phase_names[] = {"booting", "configuring", "enabling", "approach", "hold",
                                          "run",     "stopping",    "halted",   "done"};

const char *og_app_phase_name(enum og_app_phase ph)
{
    return (unsigned)ph < sizeof(phase_names) / sizeof(phase_names[0]) ? phase_names[ph] : "?";
}

/* Whole servo periods in t_s (rounded), at least 1. */
static uint32_t cycles_of(const og_machine *m, og_real t_s)
{
    const og_real n = t_s / m->servo_period_s + (og_real)0.5;
    return n < (og_real)1 ? 1u : (uint32_t)n;
}

/* The time of controller cycle `cycle` (s), for a fault's record: computed where one is raised
 * (in the fixed build no float runs every period for it). */
static og_real cycle_time_s(const og_machine *m, uint32_t cycle)
{
    return (og_real)cycle * m->servo_period_s;
}

void og_app_params_defaults(const og_machine *m, og_real omega_rad_s, og_real sat_budget_s,
                            og_app_params *p)
{
    memset(p, 0, sizeof(*p));
    og_co_cfg_defaults(&p->co);
    p->co.sync_period_us = (uint32_t)(m->servo_period_s * (og_real)1e6 + (og_real)0.5);
    p->co.max_torque_permille = (uint16_t)m->force_max_permille;
    og_servo_config_defaults(m, omega_rad_s, sat_budget_s, &p->servo);
    og_cia402_cfg_defaults(&p->cia402);
    p->boot_timeout_us = 5000000u;
    p->configure_timeout_us = 5000000u;
    p->enable_timeout_cycles = cycles_of(m, (og_real)5);
    p->hold_cycles = cycles_of(m, (og_real)0.5);
    p->stop_cycles = cycles_of(m, (og_real)0.3);
    p->settle_timeout_cycles = cycles_of(m, (og_real)2);
    p->overrun_fault_periods = 3;
    p->approach_slowdown = (og_real)2;
    p->start_tol_m = (og_real)1e-5;
    p->in_position_m = (og_real)10e-6;
    p->in_position_m_s = (og_real)1e-3;
    og_check_options_defaults(&p->mdi_check);
    og_gcode_setup_defaults(&p->gcode);
}

/* Queue an MDI reply; the oldest is dropped when the port has not read the queue. */
static void reply(og_app *a, int client, const char *text)
{
    if (a->n_reply == OG_APP_REPLIES) {
        memmove(&a->reply[0], &a->reply[1], sizeof(a->reply[0]) * (OG_APP_REPLIES - 1));
        a->n_reply--;
    }
    og_app_reply *r = &a->reply[a->n_reply++];
    r->client = client;
    og_sbuf b;
    og_sb_init(&b, r->text, sizeof(r->text));
    og_sb_puts(&b, text);
}

/* End with an error (exit code 1); the first error is kept. */
static void set_error(og_app *a, const char *what, const char *detail)
{
    a->exit_code = 1;
    if (a->error[0] != '\0') {
        return;
    }
    og_sbuf b;
    og_sb_init(&b, a->error, sizeof(a->error));
    og_sb_puts(&b, what);
    og_sb_puts(&b, detail);
}

/* Append "1 (x), 3 (z)" for the nodes i with bad[i]. */
static void put_nodes(og_sbuf *b, const og_app_params *p, const bool bad[OG_APP_AXES])
{
    bool first = true;
    for (int i = 0; i < OG_APP_AXES; i++) {
        if (bad[i]) {
            og_sb_puts(b, first ? "" : ", ");
            og_sb_putu(b, p->co.node_id[i]);
            og_sb_puts(b, " (");
            og_sb_putc(b, "xyz"[i]);
            og_sb_putc(b, ')');
            first = false;
        }
    }
}

static void enter(og_app *a, enum og_app_phase ph, uint32_t now_us)
{
    a->phase = ph;
    a->phase_cycles = 0;
    a->t_phase_us = now_us;
}

/* The latched fault: "drive emergency 0x2310 (axis z, node 3) at t = 2.2 s". Codes (EMCY,
 * statusword) in hexadecimal, other values as numbers. */
static void put_fault(og_sbuf *b, const og_app_params *p, const og_servo_state *ss,
                      bool with_time)
{
    og_sb_puts(b, og_servo_fault_name(ss->fault));
    if (ss->fault == OG_SERVO_EMCY || ss->fault == OG_SERVO_STATUSWORD) {
        og_sb_putc(b, ' ');
        og_sb_puthex(b, (uint32_t)ss->fault_value, 4);
    } else if (ss->fault != OG_SERVO_STOP_REQUEST) {
        og_sb_puts(b, " value ");
        og_sb_putr(b, ss->fault_value);
    }
    if (ss->fault_axis >= 0 && ss->fault_axis < 3) {
        og_sb_puts(b, " (axis ");
        og_sb_putc(b, "xyz"[ss->fault_axis]);
        og_sb_puts(b, ", node ");
        og_sb_putu(b, p->co.node_id[ss->fault_axis]);
        og_sb_putc(b, ')');
    }
    if (with_time) {
        og_sb_puts(b, " at t = ");
        og_sb_putr(b, ss->fault_time_s);
        og_sb_puts(b, " s");
    }
}

/* The end of a run: HALTED (halt_on_fault, after a fault or an error, no stop request) or DONE,
 * where the drives go back to pre-operational (their heartbeat consumers stay quiet). */
static void finish(const og_app_params *p, og_app *a, uint32_t now_us, og_co_tx *tx)
{
    if (a->ss.faulted && a->ss.fault != OG_SERVO_STOP_REQUEST) {
        char why[140];
        og_sbuf b;
        og_sb_init(&b, why, sizeof(why));
        put_fault(&b, p, &a->ss, true);
        og_sb_puts(&b, "; every drive quick-stopped, then disabled");
        set_error(a, "fault: ", why);
    }
    if (p->halt_on_fault && a->exit_code != 0 && !a->stop_requested) {
        if (a->reset_client >= 0) {
            char text[OG_MDI_REPLY_MAX];
            og_sbuf b;
            og_sb_init(&b, text, sizeof(text));
            og_sb_puts(&b, "error: reset failed: ");
            og_sb_puts(&b, a->error);
            reply(a, a->reset_client, text);
            a->reset_client = -1;
        }
        enter(a, OG_APP_HALTED, now_us);
        return;
    }
    og_co_nmt(&p->co, &a->m, OG_CO_NMT_PREOP, 0, tx);
    enter(a, OG_APP_DONE, now_us);
}

int og_app_start(const og_machine *m, const og_app_params *p, og_app *a, uint32_t now_us,
                 og_co_tx *tx)
{
    memset(a, 0, sizeof(*a));
    /* Each refusal says what it refused (a->refused, og_app_refusal_name). */
    if (og_co_cfg_validate(&p->co) != OG_OK || p->co.sync_period_us == 0) {
        a->refused = OG_APP_REFUSED_CANOPEN;
        return OG_EINVAL;
    }
    if (!(m->servo_period_s > 0)) {
        a->refused = OG_APP_REFUSED_PERIOD;
        return OG_EINVAL;
    }
    a->tpdo1_slot = -1;
    for (int k = 0; k < p->co.n_pdos; k++) {
        if (p->co.pdo[k] == &og_co_tpdo1_pos_vel) {
            a->tpdo1_slot = k;
        }
    }
    if (a->tpdo1_slot < 0) {
        a->refused = OG_APP_REFUSED_TPDO1;
        return OG_EINVAL;
    }
#ifdef OG_REAL_FIXED
    /* The supervisor's integer clock (motion.h): the period and the lead in og_fx_time. */
    if (og_fx_traj_time_from_s(m->servo_period_s, &a->period_fx) != OG_OK ||
        og_fx_traj_time_from_s(p->servo.feedforward_lead_periods * m->servo_period_s,
                               &a->lead_fx) != OG_OK ||
        a->period_fx <= 0 || a->lead_fx < 0 ||
        (a->period_us = og_servo_period_us(m->servo_period_s)) == 0) {
        a->refused = OG_APP_REFUSED_FX_CLOCK;
        return OG_EINVAL;
    }
    bool fits = true;
    a->in_position_fx = og_fx_from_real(p->in_position_m, OG_FX_LEN_FRAC, &fits);
    a->in_position_v_fx = og_fx_from_real(p->in_position_m_s, OG_FX_VEL_FRAC, &fits);
    if (!fits) {
        a->refused = OG_APP_REFUSED_FX_IN_POSITION;
        return OG_EINVAL;
    }
#endif
    og_servo_init(&a->ss);
    for (int i = 0; i < OG_APP_AXES; i++) {
        og_cia402_init(&a->c4[i], now_us);
    }
    og_mdi_init(&a->md, &p->mdi_check, &p->gcode);
    a->run_end_cycle = -1;
    a->reset_client = -1;
    enter(a, OG_APP_BOOT, now_us);
    og_co_master_init(&p->co, &a->m, now_us);
    return og_co_nmt(&p->co, &a->m, OG_CO_NMT_RESET_COMM, 0, tx);
}

void og_app_rx(const og_app_params *p, og_app *a, const og_co_frame *f, uint32_t now_us,
               og_co_tx *tx)
{
    if (f->flags & OG_CO_FLAG_ERR) {
        return; /* error frames: the port decodes them into og_app_set_bus_fault */
    }
    og_co_rx(&p->co, &a->m, f, now_us, tx);
}

void og_app_request_stop(og_app *a, int value)
{
    if (!a->stop_requested) {
        a->stop_requested = true;
        a->stop_value = value;
    }
}

void og_app_set_bus_fault(og_app *a, bool fault, int state)
{
    a->bus_fault = fault;
    if (fault) {
        a->bus_state = state;
    }
}

/* BOOT: every boot-up in, then the configuration scripts start. */
static void tick_boot(const og_app_params *p, og_app *a, uint32_t now_us, og_co_tx *tx)
{
    bool missing[OG_APP_AXES], any = false;
    for (int i = 0; i < OG_APP_AXES; i++) {
        missing[i] = !a->m.node[i].hb.bootup_seen;
        any = any || missing[i];
    }
    if (a->stop_requested) {
        set_error(a, "stopped by request while waiting for the drives' boot-up", "");
        finish(p, a, now_us, tx);
        return;
    }
    if (any) {
        if (now_us - a->t_phase_us >= p->boot_timeout_us) {
            char buf[96];
            og_sbuf b;
            og_sb_init(&b, buf, sizeof(buf));
            put_nodes(&b, p, missing);
            og_sb_puts(&b, ": check the bus and the drive's power");
            set_error(a, "no boot-up from drive node ", buf);
            finish(p, a, now_us, tx);
        }
        return;
    }
    for (int i = 0; i < OG_APP_AXES; i++) {
        if (og_co_configure(&p->co, &a->m, i, now_us, tx) != OG_OK) {
            set_error(a, "cannot start the configuration of the drives", "");
            finish(p, a, now_us, tx);
            return;
        }
    }
    enter(a, OG_APP_CONFIGURE, now_us);
}

/* CONFIGURE: the scripts run in og_co_rx / og_co_tick; when all are done, NMT start. */
static void tick_configure(const og_app_params *p, og_app *a, uint32_t now_us, og_co_tx *tx)
{
    bool running = false;
    for (int i = 0; i < OG_APP_AXES; i++) {
        running = running || a->m.node[i].script.status == OG_CO_SCRIPT_RUNNING;
    }
    const bool late = now_us - a->t_phase_us >= p->configure_timeout_us;
    if (running && !late && !a->stop_requested) {
        return;
    }
    for (int i = 0; i < OG_APP_AXES; i++) {
        if (a->m.node[i].script.status != OG_CO_SCRIPT_DONE) {
            char rep[160], msg[190];
            og_co_script_report(&a->m.node[i].script, rep, sizeof(rep));
            og_sbuf b;
            og_sb_init(&b, msg, sizeof(msg));
            og_sb_putu(&b, p->co.node_id[i]);
            og_sb_puts(&b, " (");
            og_sb_putc(&b, "xyz"[i]);
            og_sb_puts(&b, "): configuration ");
            og_sb_puts(&b, rep);
            set_error(a, "drive node ", msg);
            finish(p, a, now_us, tx);
            return;
        }
    }
    og_co_nmt(&p->co, &a->m, OG_CO_NMT_START, 0, tx);
    enter(a, OG_APP_ENABLE, now_us);
}

unsigned og_app_tick(const og_machine *m, const og_app_params *p, og_app *a, uint32_t now_us,
                     og_co_tx *tx)
{
    (void)m;
    switch (a->phase) {
    case OG_APP_DONE:
        return 0;
    case OG_APP_HALTED:
        /* SYNC, heartbeats and their consumers go on: the status shows the machine live. */
        og_co_tick(&p->co, &a->m, now_us, tx);
        if (a->stop_requested) {
            og_co_nmt(&p->co, &a->m, OG_CO_NMT_PREOP, 0, tx);
            enter(a, OG_APP_DONE, now_us);
        }
        return 0;
    case OG_APP_BOOT:
        tick_boot(p, a, now_us, tx);
        return 0;
    case OG_APP_CONFIGURE:
        og_co_tick(&p->co, &a->m, now_us, tx);
        tick_configure(p, a, now_us, tx);
        return 0;
    default:
        break;
    }
    /* A wake-up a period late or more sends one SYNC and drops the periods that passed: they
     * are counted, and overrun_fault_periods of them is a fault. */
    const int32_t lag_us = (int32_t)(now_us - a->m.t_sync_us);
    a->lag_us = lag_us > 0 ? lag_us : 0;
    a->skipped_now = (uint16_t)(lag_us > 0 ? (uint32_t)lag_us / p->co.sync_period_us : 0u);
    const uint32_t syncs = a->m.sync_count;
    og_co_tick(&p->co, &a->m, now_us, tx);
    if (a->m.sync_count == syncs) {
        return 0;
    }
    a->skipped_syncs += a->skipped_now;
    return OG_APP_SYNC_SENT;
}

bool og_app_feedback_complete(const og_app_params *p, const og_app *a)
{
    (void)p;
    for (int i = 0; i < OG_APP_AXES; i++) {
        const og_co_node *n = &a->m.node[i];
        /* A drive whose TPDO is latched missing is not waited for any more: in lockstep each
         * wait would last the whole wall-clock bound, through the stop. */
        if (!(n->sync_rx_mask & (1u << a->tpdo1_slot)) && !n->tpdo_missing) {
            return false;
        }
    }
    return true;
}

uint32_t og_app_next_wake_us(const og_app_params *p, const og_app *a, uint32_t now_us)
{
    if (!og_app_cyclic(a)) {
        const uint32_t step = p->co.sync_period_us < 2000u ? p->co.sync_period_us : 2000u;
        return now_us + step;
    }
    return a->m.t_sync_us;
}

/* The plan of this run: none after a reset (the operator starts again). */
static const og_plan *plan_of(const og_app_params *p, const og_app *a)
{
    return a->plan_dropped ? NULL : p->plan;
}

/* The first complete feedback: the pose found is held; the approach from it is planned by
 * og_app_background, outside the cycle. */
static void take_hold(const og_machine *m, og_app *a)
{
    og_real hold_q[3];
    for (int i = 0; i < OG_APP_AXES; i++) {
        hold_q[i] = og_drive_inc_to_m(m, a->fb.position_inc[i]);
        a->hold_q_m[i] = hold_q[i];
    }
    a->have_hold = true;
    a->approach_pending = true;
    const int err = og_mot_init(&a->mo, m, hold_q);
    if (err != OG_OK) {
        set_error(a, "the pose held is not legal: ", og_strerror(err));
        og_servo_raise(&a->ss, OG_SERVO_CONTROL, -1, (og_real)err, 0);
    }
}

bool og_app_background(const og_machine *m, const og_app_params *p, og_app *a)
{
    if (!a->approach_pending) {
        return false;
    }
    a->approach_pending = false;
    if (plan_of(p, a) == NULL || a->ss.faulted) {
        return true;
    }
    og_violation viol;
    memset(&viol, 0, sizeof(viol));
    og_traj_sample s0;
    int err = og_plan_sample_at(m, plan_of(p, a), 0, &s0, NULL);
    if (err == OG_OK) {
        err = og_mot_plan_joint_move(m, a->hold_q_m, s0.q_m, p->approach_slowdown, &a->approach,
                                     a->approach_st, 2, &viol);
    }
    if (err != OG_OK) {
        char msg[120];
        og_sbuf b;
        og_sb_init(&b, msg, sizeof(msg));
        og_sb_puts(&b, og_strerror(err));
        if (viol.constraint != OG_CONSTRAINT_NONE) {
            og_sb_puts(&b, ": ");
            og_sb_puts(&b, og_constraint_name(viol.constraint));
            og_sb_puts(&b, " on ");
            og_sb_putc(&b, (viol.axis >= 0 && viol.axis < 3) ? "xyz"[viol.axis] : '-');
            og_sb_puts(&b, ": value ");
            og_sb_putr(&b, viol.value);
            og_sb_puts(&b, ", limit ");
            og_sb_putr(&b, viol.limit);
        }
        set_error(a, "the approach to the start is not legal: ", msg);
        og_servo_raise(&a->ss, OG_SERVO_CONTROL, -1, (og_real)err,
                       cycle_time_s(m, a->cycles));
    }
    return true;
}

/* Faults the master found (communication, timing, bus, stop request), raised into the servo
 * before the drives' state machines step, so that the quick stop goes out in this cycle. */
static void supervise_comm(const og_machine *m, const og_app_params *p, og_app *a, uint32_t cycle)
{
    og_servo_state *ss = &a->ss;
    for (int i = 0; i < OG_APP_AXES; i++) {
        const og_co_node *n = &a->m.node[i];
        if (n->hb.lost || n->rebooted) {
            og_servo_raise(ss, OG_SERVO_HEARTBEAT_LOST, i, 0, cycle_time_s(m, cycle));
        } else if (n->emcy.fault) {
            og_servo_raise(ss, OG_SERVO_EMCY, i, (og_real)n->emcy.fault_emcy.code,
                           cycle_time_s(m, cycle));
        } else if (n->tpdo_missing) {
            og_servo_raise(ss, OG_SERVO_TPDO_MISSING, i, (og_real)n->tpdo_missed,
                           cycle_time_s(m, cycle));
        }
    }
    if (a->skipped_now >= p->overrun_fault_periods) {
        og_servo_raise(ss, OG_SERVO_OVERRUN, -1, (og_real)a->skipped_now, cycle_time_s(m, cycle));
    }
    if (a->bus_fault) {
        og_servo_raise(ss, OG_SERVO_BUS, -1, (og_real)a->bus_state, cycle_time_s(m, cycle));
    }
    if (a->stop_requested) {
        og_servo_raise(ss, OG_SERVO_STOP_REQUEST, -1, (og_real)a->stop_value,
                       cycle_time_s(m, cycle));
    }
}

/* A drive that left Operation enabled, faulted or changed mode (seen by its state machine). */
static void supervise_drives(const og_machine *m, og_app *a, uint32_t cycle)
{
    for (int i = 0; i < OG_APP_AXES; i++) {
        if (a->c4out[i].events & (OG_CIA402_EV_LEFT_OE | OG_CIA402_EV_FAULT | OG_CIA402_EV_MODE)) {
            og_servo_raise(&a->ss, OG_SERVO_STATUSWORD, i, (og_real)a->m.node[i].statusword,
                           cycle_time_s(m, cycle));
        }
    }
}

/* Each drive's state machine toward the phase's request. */
static void step_drives(const og_app_params *p, og_app *a, uint32_t now_us)
{
    enum og_cia402_request req = OG_CIA402_REQ_ENABLE;
    if (a->phase == OG_APP_STOP) {
        req = a->phase_cycles < p->stop_cycles ? OG_CIA402_REQ_QUICK_STOP : OG_CIA402_REQ_DISABLE;
    } else if (a->ss.faulted) {
        req = OG_CIA402_REQ_QUICK_STOP;
    }
    a->all_ready = true;
    for (int i = 0; i < OG_APP_AXES; i++) {
        const og_co_node *n = &a->m.node[i];
        /* Before the first enable, a drive left in Fault or Quick stop active by an earlier
         * session is reset first (a rising edge of bit 7), then enabled. */
        enum og_cia402_request r = req;
        const enum og_cia402_state st = og_cia402_decode(n->statusword);
        if (req == OG_CIA402_REQ_ENABLE && !a->enabled && n->status_seen &&
            (st == OG_CIA402_FAULT || st == OG_CIA402_FAULT_REACTION_ACTIVE ||
             st == OG_CIA402_QUICK_STOP_ACTIVE || a->c4[i].latched)) {
            r = OG_CIA402_REQ_FAULT_RESET;
        }
        a->controlword[i] = og_cia402_step(&p->cia402, &a->c4[i], n->statusword, n->mode_display,
                                           r, now_us, &a->c4out[i]);
        a->all_ready = a->all_ready && a->c4out[i].ready;
    }
}

/* MDI: answers for moves that ended (in position), or for every waiting request once faulted
 * or when a move does not settle. */
static void mdi_answers(const og_app_params *p, og_app *a)
{
    char text[OG_MDI_REPLY_MAX];
    int who;
    if (a->ss.faulted && !a->mdi_faulted) {
        a->mdi_faulted = true;
        char why[120];
        og_sbuf b;
        og_sb_init(&b, why, sizeof(why));
        og_sb_puts(&b, "fault: ");
        put_fault(&b, p, &a->ss, false);
        while (og_mdi_abort(&a->md, why, &who, text, sizeof(text))) {
            reply(a, who, text);
        }
    }
    bool in_pos = true;
#ifdef OG_REAL_FIXED
    /* In the fixed formats (app.h). */
    int64_t fe_max_fx = 0;
    for (int i = 0; i < OG_APP_AXES; i++) {
        int64_t fe = (int64_t)a->d.fx.q[i] - a->cmd.q_fx[i];
        fe = fe < 0 ? -fe : fe;
        const int64_t v = a->cmd.qd_fx[i] < 0 ? -(int64_t)a->cmd.qd_fx[i] : a->cmd.qd_fx[i];
        fe_max_fx = fe > fe_max_fx ? fe : fe_max_fx;
        in_pos = in_pos && fe <= a->in_position_fx && v <= a->in_position_v_fx;
    }
#else
    og_real fe_max = 0;
    for (int i = 0; i < OG_APP_AXES; i++) {
        og_real fe = a->d.q_m[i] - a->cmd.q_m[i];
        fe = fe < 0 ? -fe : fe;
        const og_real v = a->cmd.qd_m_s[i] < 0 ? -a->cmd.qd_m_s[i] : a->cmd.qd_m_s[i];
        fe_max = fe > fe_max ? fe : fe_max;
        in_pos = in_pos && fe <= p->in_position_m && v <= p->in_position_m_s;
    }
#endif
    a->settle_cycles = og_mdi_settling(&a->md, &a->mo) ? a->settle_cycles + 1 : 0;
    if (a->settle_cycles > p->settle_timeout_cycles) {
        char why[128];
        og_sbuf b;
        og_sb_init(&b, why, sizeof(why));
        og_sb_puts(&b, "not in position ");
        og_sb_putr(&b, (og_real)p->settle_timeout_cycles * (og_real)p->co.sync_period_us * (og_real)1e-6);
        og_sb_puts(&b, " s after the move: following error ");
#ifdef OG_REAL_FIXED
        const og_real fe_max = og_fx_to_real(fe_max_fx, OG_FX_LEN_FRAC);
#endif
        og_sb_putr(&b, fe_max * (og_real)1e6);
        og_sb_puts(&b, " um");
        if (og_mdi_abort(&a->md, why, &who, text, sizeof(text))) {
            reply(a, who, text);
        }
        a->settle_cycles = 0;
    }
    while (!a->ss.faulted && og_mdi_poll(&a->md, &a->mo, in_pos, &who, text, sizeof(text))) {
        reply(a, who, text);
    }
}

/* The drives that are not in Operation enabled: "node 1: Switch on disabled, ...". */
static void enable_timeout(const og_app_params *p, og_app *a)
{
    char buf[160];
    og_sbuf b;
    og_sb_init(&b, buf, sizeof(buf));
    bool first = true;
    for (int i = 0; i < OG_APP_AXES; i++) {
        if (!a->c4out[i].ready) {
            og_sb_puts(&b, first ? "node " : ", node ");
            og_sb_putu(&b, p->co.node_id[i]);
            og_sb_puts(&b, ": ");
            og_sb_puts(&b, og_cia402_state_name(a->c4out[i].state));
            first = false;
        }
    }
    set_error(a, "drives not in Operation enabled: ", buf);
}

/* Phase sequencing at the end of a cycle. */
static void sequence(const og_machine *m, const og_app_params *p, og_app *a, uint32_t cycle,
                     uint32_t now_us, og_co_tx *tx)
{
    a->phase_cycles++;
    const uint32_t pc = a->phase_cycles;
    if (a->ss.faulted && a->phase != OG_APP_STOP) {
        enter(a, OG_APP_STOP, now_us);
    } else if (a->phase == OG_APP_ENABLE && a->all_ready && a->have_hold && !a->approach_pending &&
               pc >= p->hold_cycles) {
        if (plan_of(p, a) != NULL) {
            og_mot_start(&a->mo, m, &a->approach, p->start_tol_m);
            enter(a, OG_APP_APPROACH, now_us);
        } else {
            enter(a, OG_APP_RUN, now_us); /* MDI alone: from where the machine is */
            if (a->reset_client >= 0) {
                reply(a, a->reset_client, "ok");
                a->reset_client = -1;
            }
        }
    } else if (a->phase == OG_APP_APPROACH && a->mo.state == OG_MOT_IDLE) {
        enter(a, OG_APP_HOLD, now_us);
    } else if (a->phase == OG_APP_HOLD && pc >= p->hold_cycles) {
        if (og_mot_start(&a->mo, m, plan_of(p, a), p->start_tol_m) != OG_OK) {
            og_servo_raise(&a->ss, OG_SERVO_CONTROL, -1, (og_real)OG_EINVAL,
                           cycle_time_s(m, cycle));
        }
        enter(a, OG_APP_RUN, now_us);
    } else if (a->phase == OG_APP_RUN) {
        /* The path runs for the duration; a program to its end (then held), cut short by the
         * duration with a controlled stop; MDI until a stop request. */
        if (a->plan_dropped) {
            return; /* after a reset: MDI until a stop request */
        }
        const bool over = p->duration_cycles > 0 && pc >= p->duration_cycles;
        if (p->path_mode) {
            if (over) {
                /* Cut short while moving: stop as on an operator's stop request. */
                if (a->mo.state != OG_MOT_IDLE) {
                    og_servo_raise(&a->ss, OG_SERVO_STOP_REQUEST, -1, 0, cycle_time_s(m, cycle));
                }
                enter(a, OG_APP_STOP, now_us);
            }
            return;
        }
        if (over && a->mo.state != OG_MOT_IDLE && !a->stop_asked) {
            og_mot_stop(&a->mo);
            a->stop_asked = true;
        }
        bool end_now = false;
        if (p->duration_cycles > 0) {
            end_now = over && a->mo.state == OG_MOT_IDLE;
        } else if (p->plan != NULL && !p->mdi && a->mo.state == OG_MOT_IDLE && a->mo.ended >= 2) {
            if (a->run_end_cycle < 0) {
                a->run_end_cycle = (int32_t)pc;
            }
            end_now = pc >= (uint32_t)a->run_end_cycle + p->hold_cycles;
        }
        if (end_now) {
            enter(a, OG_APP_STOP, now_us);
        }
    } else if (a->phase == OG_APP_STOP && pc >= 2 * p->stop_cycles) {
        finish(p, a, now_us, tx);
    } else if (a->phase == OG_APP_ENABLE && !a->all_ready && pc > p->enable_timeout_cycles) {
        enable_timeout(p, a);
        enter(a, OG_APP_STOP, now_us);
    }
}

void og_app_cycle(const og_machine *m, const og_app_params *p, og_app *a, uint32_t now_us,
                  og_co_tx *tx)
{
    if (!og_app_cyclic(a)) {
        return;
    }
    a->cycle_phase = a->phase;
    a->cycle_phase_cycles = a->phase_cycles;
    for (int i = 0; i < OG_APP_AXES; i++) {
        const og_co_node *n = &a->m.node[i];
        a->fb.position_inc[i] = n->position_inc;
        a->fb.velocity_inc_s[i] = n->velocity_inc_s;
        a->fb.fresh[i] = (n->sync_rx_mask & (1u << a->tpdo1_slot)) != 0;
    }
    if (!a->have_hold && a->fb.fresh[0] && a->fb.fresh[1] && a->fb.fresh[2]) {
        take_hold(m, a);
    }

    /* Supervision, then the drives' state machines: a fault seen here sends the quick stop of
     * every drive in this cycle. */
    const uint32_t cycle = a->cycles; /* a fault's time: cycle_time_s */
    const bool supervised = a->phase != OG_APP_STOP && a->enabled;
    if (supervised) {
        supervise_comm(m, p, a, cycle);
    } else if (a->phase == OG_APP_ENABLE && a->stop_requested) {
        og_servo_raise(&a->ss, OG_SERVO_STOP_REQUEST, -1, (og_real)a->stop_value,
                       cycle_time_s(m, cycle));
    }
    const bool faulted_before = a->ss.faulted;
    step_drives(p, a, now_us);
    if (supervised) {
        supervise_drives(m, a, cycle);
    }

    /* Desired state: the motion supervisor (holding, approach, path, program, MDI); while
     * stopping, where the motion was, at rest (the drives quick-stop anyway). */
    if (a->phase == OG_APP_STOP) {
        og_traj_sample_zero_rates(&a->d);
        a->ff = a->d;
    } else if (a->have_hold) {
#ifdef OG_REAL_FIXED
        og_mot_step_ff_fx(&a->mo, a->period_fx, a->lead_fx, &a->d, &a->ff);
#else
        og_mot_step_ff(&a->mo, m, m->servo_period_s,
                       p->servo.feedforward_lead_periods * m->servo_period_s, &a->d, &a->ff);
#endif
        if (a->mo.state != OG_MOT_IDLE && a->mo.plan != NULL) {
            a->aux = a->mo.plan->entries[a->mo.entry].aux;
        }
    }

    /* The servo cycle. Its torque goes out from the start: a drive applies it only in
     * Operation enabled, so the z axis is held from the moment its brake opens. */
    if (a->have_hold) {
#ifdef OG_REAL_FIXED
        /* The motion supervisor's fixed-point samples as they are (motion.h). */
        og_servo_cycle_fx(m, &p->servo, &a->ss, &a->d, &a->ff, a->d.fx_ok ? &a->d.fx : NULL,
                          a->ff.fx_ok ? &a->ff.fx : NULL, &a->fb, (og_fx_time)cycle * a->period_fx,
                          a->period_us, &a->cmd);
#else
        og_servo_cycle(m, &p->servo, &a->ss, &a->d, &a->ff, &a->fb, cycle_time_s(m, cycle),
                       m->servo_period_s, &a->cmd);
#endif
    }
    /* A fault latched in this cycle after the drives stepped (a drive's own state change, the
     * servo's following error, missing feedback, saturation): every drive is stepped again
     * toward quick stop, so that it goes out with this cycle's RPDOs. */
    if (!faulted_before && a->ss.faulted) {
        step_drives(p, a, now_us);
    }
    if (!a->all_ready && a->phase != OG_APP_STOP && !a->ss.faulted) {
        og_ctl_init(&a->ss.ctl); /* no integral wind-up while enabling */
    } else if (!a->enabled) {
        a->enabled = true;
        a->enabled_cycle = a->cycles;
    }
    og_co_send_rpdos(&p->co, &a->m, now_us, a->cmd.torque_permille, a->controlword, tx);

    if (p->mdi) {
        mdi_answers(p, a);
    }
    /* The measured pose: the law's own MGD of it when it ran this cycle. */
#ifdef OG_REAL_FIXED
    if (a->cmd.ctl.pose_ok) {
        for (int i = 0; i < OG_APP_AXES; i++) {
            a->p_fx[i] = a->cmd.pose_fx[i];
        }
    } else if (a->have_hold && p->servo.fx.ready) {
        og_fx_kin_mgd(&p->servo.fx.kin, a->cmd.q_fx, a->p_fx);
    }
#else
    if (a->cmd.ctl.pose_ok) {
        for (int i = 0; i < OG_APP_AXES; i++) {
            a->p_m[i] = a->cmd.ctl.p_m[i];
        }
    } else {
        og_kin_mgd(m, a->cmd.q_m, a->p_m);
    }
#endif
    a->cycles++;
    a->run_cycles += a->phase == OG_APP_RUN;
    sequence(m, p, a, cycle, now_us, tx);
}

/* True when line (len bytes) is the request word w, blanks around it allowed. */
static bool is_word(const char *line, size_t len, const char *w)
{
    size_t i = 0, n = strlen(w);
    while (i < len && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) {
        i++;
    }
    if (len - i < n || memcmp(line + i, w, n) != 0) {
        return false;
    }
    for (i += n; i < len; i++) {
        if (line[i] != ' ' && line[i] != '\t' && line[i] != '\r') {
            return false;
        }
    }
    return true;
}

/* What still shows the cause of the fault, "" when nothing does: the bus, a drive without
 * heartbeat now. (A drive in Fault is reset by the restart; one that stays there, or does not
 * boot, fails the restart with its reason.) */
static void reset_blocker(const og_app_params *p, const og_app *a, uint32_t now_us, og_sbuf *b)
{
    if (a->bus_fault) {
        og_sb_puts(b, "CAN bus-off or error passive (state ");
        og_sb_puti(b, a->bus_state);
        og_sb_putc(b, ')');
        return;
    }
    for (int i = 0; i < OG_APP_AXES; i++) {
        const og_co_hb *hb = &a->m.node[i].hb;
        const uint32_t silent_us = now_us - hb->last_us;
        if (p->co.hb_consumer_ms != 0 &&
            (!hb->armed || silent_us >= (uint32_t)p->co.hb_consumer_ms * 1000u)) {
            og_sb_puts(b, "drive node ");
            og_sb_putu(b, p->co.node_id[i]);
            og_sb_puts(b, " (");
            og_sb_putc(b, "xyz"[i]);
            og_sb_puts(b, "): no heartbeat");
            return;
        }
    }
}

/* Start again from BOOT, keeping the counters; the plan is not resumed. */
static void restart(const og_app_params *p, og_app *a, int client, uint32_t now_us,
                    og_co_tx *tx)
{
    og_servo_init(&a->ss);
    for (int i = 0; i < OG_APP_AXES; i++) {
        og_cia402_init(&a->c4[i], now_us);
    }
    og_mdi_init(&a->md, &p->mdi_check, &p->gcode);
    a->have_hold = a->enabled = a->all_ready = a->approach_pending = false;
    a->stop_asked = a->mdi_faulted = false;
    a->run_end_cycle = -1;
    a->settle_cycles = 0;
    a->exit_code = 0;
    a->error[0] = '\0';
    a->plan_dropped = true;
    a->reset_client = client;
    a->resets++;
    enter(a, OG_APP_BOOT, now_us);
    og_co_master_init(&p->co, &a->m, now_us);
    og_co_nmt(&p->co, &a->m, OG_CO_NMT_RESET_COMM, 0, tx);
}

void og_app_mdi(const og_machine *m, const og_app_params *p, og_app *a, int client,
                const char *line, size_t len, uint32_t now_us, og_co_tx *tx)
{
    char text[OG_MDI_REPLY_MAX];
    og_sbuf b;
    og_sb_init(&b, text, sizeof(text));
    if (len > OG_MDI_LINE_MAX) {
        reply(a, client, "error: request longer than 255 bytes");
        return;
    }
    if (is_word(line, len, "reset")) {
        if (a->phase != OG_APP_HALTED) {
            og_sb_puts(&b, a->ss.faulted ? "error: the drives are stopping: reset once halted"
                                         : "error: nothing to reset: no fault latched");
            reply(a, client, text);
            return;
        }
        og_sb_puts(&b, "error: reset refused: ");
        const size_t head = b.len;
        reset_blocker(p, a, now_us, &b);
        if (b.len != head) {
            reply(a, client, text);
            return;
        }
        restart(p, a, client, now_us, tx);
        return;
    }
    const char *not_ready = NULL;
    if (!p->mdi) {
        not_ready = "not ready: MDI is not served";
    } else if (a->phase == OG_APP_HALTED) {
        og_sb_puts(&b, "error: fault latched (");
        og_sb_puts(&b, a->error);
        og_sb_puts(&b, "): send 'reset' once its cause is gone");
        reply(a, client, text);
        return;
    } else if (a->ss.faulted) {
        not_ready = "fault latched: the drives are stopping";
    } else if (a->phase == OG_APP_STOP || a->phase == OG_APP_DONE) {
        not_ready = "stopping";
    } else if (a->phase != OG_APP_RUN) {
        not_ready = "not ready: the machine is enabling";
    }
    if (not_ready != NULL) {
        og_sb_puts(&b, "error: ");
        og_sb_puts(&b, not_ready);
        reply(a, client, text);
        return;
    }
    if (og_mdi_request(&a->md, &a->mo, m, client, line, len, text, sizeof(text)) ==
        OG_MDI_REPLIED) {
        reply(a, client, text);
    }
}

int og_app_mdi_reply(og_app *a, int *client, char *text, size_t n)
{
    if (a->n_reply == 0) {
        return 0;
    }
    *client = a->reply[0].client;
    og_sbuf b;
    og_sb_init(&b, text, n);
    og_sb_puts(&b, a->reply[0].text);
    a->n_reply--;
    memmove(&a->reply[0], &a->reply[1], sizeof(a->reply[0]) * a->n_reply);
    return 1;
}

void og_app_view(const og_app *a, og_traj_sample *d, og_servo_command *cmd, og_real p_m[3])
{
    if (d != NULL) {
        *d = a->d;
#ifdef OG_REAL_FIXED
        og_traj_sample_fill_real(d);
#endif
    }
    if (cmd != NULL) {
        *cmd = a->cmd;
#ifdef OG_REAL_FIXED
        og_servo_command_fill_real(cmd);
#endif
    }
    if (p_m != NULL) {
        for (int i = 0; i < OG_APP_AXES; i++) {
#ifdef OG_REAL_FIXED
            p_m[i] = og_fx_to_real(a->p_fx[i], OG_FX_LEN_FRAC);
#else
            p_m[i] = a->p_m[i];
#endif
        }
    }
}

void og_app_status_get(const og_app *a, og_app_status *st)
{
    og_traj_sample d;
    og_servo_command cmd;
    og_real p[3];
    og_app_view(a, &d, &cmd, p);
    st->state = og_mot_state_name(a->mo.state);
    st->phase = og_app_phase_name(a->phase);
    st->line = og_mot_line(&a->mo);
    for (int i = 0; i < OG_APP_AXES; i++) {
        st->p_m[i] = p[i];
        st->q_m[i] = cmd.q_m[i];
        st->position_inc[i] = a->fb.position_inc[i];
        st->following_error_m[i] = d.q_m[i] - cmd.q_m[i];
    }
    st->fault = a->ss.faulted ? og_servo_fault_name(a->ss.fault) : "";
    st->cycles = a->cycles;
    st->aux = &a->aux;
}

bool og_app_done(const og_app *a)
{
    return a->phase == OG_APP_DONE;
}

bool og_app_cyclic(const og_app *a)
{
    return a->phase >= OG_APP_ENABLE && a->phase <= OG_APP_STOP;
}
