/* fx_bench.c - instructions per servo period of the fixed-point servo path (fx_bench.h). */
#include "tests/mcu/fx_bench.h"

#include "firmware/blend.h"
#include "firmware/fx_ctl.h"
#include "firmware/fx_traj.h"
#include "firmware/trajectory.h"
#include "hal/mcu/insn.h"

#define KNOTS (OG_BLEND_KNOTS + 1) /* the compiled motion's knots, as motion.c has them */
#define OFFSET_SPAN 7              /* feedback position offsets -3..3 increments */
#define NODES 12                   /* kept samples, as motion.h's OG_MOT_FF_NODES */

/* The timed sequence's parts (og_mcu_fx_bench_period). */
enum { SPLIT_SAMPLES, SPLIT_FEEDBACK, SPLIT_CTL, SPLIT_N };

/* The finer split (og_mcu_fx_bench_parts), measured; sample_joint and law are derived. One
 * og_fx_isqrt64 and one og_fx_div, the integer primitives the kinematics call most, and the
 * closed-form MGD and og_fx_kin_jac (the law's when it has no last pose to start from), apart. */
enum {
    PART_PATH,
    PART_MGI,
    PART_MGD,
    PART_TERMS,
    PART_FRICTION,
    PART_TORQUE,
    PART_ISQRT,
    PART_DIV,
    PART_MGD_CLOSED,
    PART_JAC_ALONE,
    PART_N
};

/* The constants of the fixed path, built once from the og_machine (host side). */
typedef struct fx_bench_model {
    og_fx_kin_model kin;
    og_fx_dyn_model dyn;
    og_fx_ctl_params ctl; /* the law for the machine's period, the drive conversions */
    og_fx_traj traj;      /* the thesis circle, compiled */
    og_fx_traj_knot knots[KNOTS];
    og_fx_time period; /* T, Q16 us */
    og_fx_time lead;   /* the feedforward's lead, feedforward_lead_periods T, Q16 us */
    int k;             /* its newest node, k periods ahead, and the nodes' weights */
    int32_t w[3];      /* (og_fx_lead_weights) */
    int64_t inc_per_m; /* encoder increments per metre, rounded: the bench's feedback */
} fx_bench_model;

/* One period's inputs and results. */
typedef struct fx_bench_state {
    og_fx_ctl_state ctl;
    int32_t fb_inc[3];   /* the drives' position actual (0x6064), increments */
    int32_t fb_inc_s[3]; /* velocity actual (0x606C), increments/s */
    og_fx_sample node[NODES]; /* the samples at periods j, kept at j mod (k + 1) */
    bool kept;                /* node holds the k + 1 periods from the last one's on */
    og_fx_sample d;           /* the reference at t_k */
    og_fx_sample ff;          /* the feedforward at t_k + lead: its joint state */
    og_fx_len q[3];      /* the feedback converted */
    og_fx_vel qd[3];
    og_fx_ctl_output out;
} fx_bench_state;

/* Instructions of one part over the periods. */
typedef struct fx_stats {
    uint64_t sum;
    uint32_t max;
    uint32_t n;
} fx_stats;

/* The timed function and the finer split: external and never inlined, so that the image holds
 * each under its own name for check-image --entry. */
__attribute__((noinline)) int og_mcu_fx_bench_period(const fx_bench_model *m, fx_bench_state *s,
                                                     uint32_t k, uint32_t insn[SPLIT_N]);
__attribute__((noinline)) void og_mcu_fx_bench_parts(const fx_bench_model *m,
                                                     const fx_bench_state *s, uint32_t k,
                                                     uint32_t insn[PART_N]);

static fx_bench_model model;
static fx_bench_state st;
static fx_stats total, split[SPLIT_N], part[PART_N], sample_joint, law;
static uint32_t max_at_period, saturated_periods, errors;
static int first_error = OG_OK;
static volatile int32_t sink[3]; /* the finer split's results otherwise unused, kept */

#ifdef OG_MCU_CANARY_DOUBLE
/* A deliberate double in the timed function (the canary image): the fx-path check must name it. */
volatile double og_mcu_fx_canary;
#endif
#ifdef OG_MCU_CANARY_FLOAT
/* A deliberate float in the timed function (the fixed image's canary). */
volatile float og_mcu_fx_canary_f;
#endif

/* Instructions from stamp a to the later stamp b (SysTick counts down). */
static inline uint32_t between(uint32_t a, uint32_t b)
{
    return ((a - b) & 0xFFFFFFu) * OG_MCU_INSN_PER_TICK;
}

static void stats_add(fx_stats *s, uint32_t v)
{
    s->sum += v;
    s->max = v > s->max ? v : s->max;
    s->n++;
}

static uint32_t stats_mean(const fx_stats *s)
{
    return s->n ? (uint32_t)((s->sum + s->n / 2) / s->n) : 0;
}

/* Sample of period j + ahead, into its node. */
static int take_node(const fx_bench_model *m, fx_bench_state *s, uint32_t j)
{
    return og_fx_traj_sample(&m->kin, &m->traj, (og_fx_time)j * m->period,
                             &s->node[j % (uint32_t)(m->k + 1)]);
}

/* One servo period k of the fixed path, as the fixed build's servo cycle runs it
 * (og_mot_step_ff_fx): the sample k periods ahead (the first k are taken before, as
 * og_mot_start keeps them; all k + 1 if they were not), the reference
 * kept from an earlier period, the feedforward interpolated (sampled at the lead where the
 * newest node is past the path's end, as the app samples it across an entry's end); the
 * feedback's conversions, the law. insn[] gets each part's instructions. Returns OG_OK or the first code that is not. */
int og_mcu_fx_bench_period(const fx_bench_model *m, fx_bench_state *s, uint32_t k,
                           uint32_t insn[SPLIT_N])
{
    const uint32_t t0 = og_mcu_insn_stamp();
    const uint32_t n = (uint32_t)m->k + 1u, kk = (uint32_t)m->k;
    int rd = OG_OK;
    for (uint32_t j = s->kept ? kk : 0; j <= kk && rd == OG_OK; j++) {
        rd = take_node(m, s, k + j);
    }
    s->kept = rd == OG_OK;
    s->d = s->node[k % n];
    int rf = OG_OK;
    if ((og_fx_time)(k + kk) * m->period <= m->traj.t_f) {
        og_fx_sample_interp_joint(m->w, &s->node[(k + kk - 2) % n], &s->node[(k + kk - 1) % n],
                                  &s->node[(k + kk) % n], &s->ff);
    } else {
        /* The newest node past the path's end (the app's plan is at rest there): exact. */
        rf = og_fx_traj_sample(&m->kin, &m->traj, (og_fx_time)k * m->period + m->lead, &s->ff);
    }
    const uint32_t t1 = og_mcu_insn_stamp();
    for (int i = 0; i < 3; i++) {
        s->q[i] = og_fx_drive_inc_to_len(&m->ctl.drive, s->fb_inc[i]);
        s->qd[i] = og_fx_drive_inc_s_to_vel(&m->ctl.drive, s->fb_inc_s[i]);
    }
    const uint32_t t2 = og_mcu_insn_stamp();
    const int rc = og_fx_ctl_step(&m->kin, &m->dyn, &m->ctl, &s->ctl, s->d.q, s->d.qd, s->ff.qd,
                                  s->ff.qdd, s->q, s->qd, m->ctl.period_us, &s->out);
    const uint32_t t3 = og_mcu_insn_stamp();
    insn[SPLIT_SAMPLES] = between(t0, t1);
    insn[SPLIT_FEEDBACK] = between(t1, t2);
    insn[SPLIT_CTL] = between(t2, t3);
#ifdef OG_MCU_CANARY_DOUBLE
    og_mcu_fx_canary = og_mcu_fx_canary * 1.5;
#endif
#ifdef OG_MCU_CANARY_FLOAT
    og_mcu_fx_canary_f = og_mcu_fx_canary_f * 1.5f;
#endif
    return rd != OG_OK ? rd : (rf != OG_OK ? rf : rc);
}

/* The pieces of period k just run, timed apart on its inputs (all pure functions: the law's
 * state is not touched): the path part of its new sample (the rest of the samples part is the
 * sample's og_fx_kin_cart_to_joint and the feedforward's interpolation) and that sample's MGI,
 * og_fx_ctl_step's MGD and J (og_fx_kin_mgd_jac_near from the pose the step kept: one Newton
 * pass and J from its cofactors, as from the step's own start a fraction of a micron away),
 * dynamic terms, friction and the three torque conversions (the rest of the step is the law:
 * errors, integral, PID, A w, saturation); one og_fx_isqrt64 (the MGI's first root), one
 * og_fx_div (p_1 / q_1, Q28), the closed-form MGD and og_fx_kin_jac. */
void og_mcu_fx_bench_parts(const fx_bench_model *m, const fx_bench_state *s, uint32_t k,
                           uint32_t insn[PART_N])
{
    og_fx_len x[3], pose[3], qi[3];
    og_fx_vel xd[3];
    og_fx_acc xdd[3];
    og_fx_ratio j[3][3];
    og_fx_dyn_terms terms;
    og_fx_force fric[3];
    bool sat;

    const uint32_t t0 = og_mcu_insn_stamp();
    const uint32_t ahead = k + (uint32_t)m->k;
    const og_fx_sample *newest = &s->node[ahead % (uint32_t)(m->k + 1)];
    (void)og_fx_traj_path_at(&m->traj, (og_fx_time)ahead * m->period, x, xd, xdd);
    const uint32_t t1 = og_mcu_insn_stamp();
    (void)og_fx_kin_mgi(&m->kin, newest->p, qi);
    const uint32_t t1m = og_mcu_insn_stamp();
    (void)og_fx_kin_mgd_jac_near(&m->kin, s->q, s->ctl.last_pose, pose, j);
    const uint32_t t3 = og_mcu_insn_stamp();
    (void)og_fx_dyn_terms_from_jac(&m->dyn, s->q, pose, s->qd, j, &terms);
    const uint32_t t4 = og_mcu_insn_stamp();
    og_fx_dyn_friction(&m->dyn, s->qd, s->ff.qd, fric);
    const uint32_t t5 = og_mcu_insn_stamp();
    for (int i = 0; i < 3; i++) {
        sink[i] = og_fx_drive_force_to_permille(&m->ctl.drive, s->out.force[i], &sat);
    }
    const uint32_t t6 = og_mcu_insn_stamp();
    const uint64_t r2 = (uint64_t)(m->kin.leg_length_sq - (int64_t)s->d.p[1] * s->d.p[1] -
                                   (int64_t)s->d.p[2] * s->d.p[2]);
    const int64_t num = (int64_t)s->d.p[0] * ((int64_t)1 << OG_FX_RATIO_FRAC);
    const uint32_t t7 = og_mcu_insn_stamp();
    sink[0] = (int32_t)og_fx_isqrt64(r2);
    const uint32_t t8 = og_mcu_insn_stamp();
    sink[1] = og_fx_div(num, s->q[0]);
    const uint32_t t9 = og_mcu_insn_stamp();
    og_fx_len closed[3];
    (void)og_fx_kin_mgd(&m->kin, s->q, closed);
    const uint32_t t10 = og_mcu_insn_stamp();
    (void)og_fx_kin_jac(closed, s->q, j);
    const uint32_t t11 = og_mcu_insn_stamp();
    insn[PART_PATH] = between(t0, t1);
    insn[PART_MGI] = between(t1, t1m);
    insn[PART_MGD] = between(t1m, t3);
    insn[PART_TERMS] = between(t3, t4);
    insn[PART_FRICTION] = between(t4, t5);
    insn[PART_TORQUE] = between(t5, t6);
    insn[PART_ISQRT] = between(t7, t8);
    insn[PART_DIV] = between(t8, t9);
    insn[PART_MGD_CLOSED] = between(t9, t10);
    insn[PART_JAC_ALONE] = between(t10, t11);
}

/* a - b, 0 when quantisation makes it negative. */
static uint32_t rest_of(uint32_t a, uint32_t b)
{
    return a > b ? a - b : 0;
}

/* round(x inc_per_m / 2^frac): a Q(frac) metre quantity in encoder increments. */
static int32_t to_inc(int32_t x, int64_t inc_per_m, int frac)
{
    return og_fx_sat32(og_fx_rshift64((int64_t)x * inc_per_m, frac));
}

/* The feedback of period k: the desired joint state of the period before (s->d) in encoder
 * increments, the position offset by (3 k + 5 i) mod 7 - 3 increments. */
static void feedback(const fx_bench_model *m, fx_bench_state *s, uint32_t k)
{
    for (int i = 0; i < 3; i++) {
        const int32_t offset = (int32_t)((3u * k + 5u * (uint32_t)i) % OFFSET_SPAN) - 3;
        s->fb_inc[i] = to_inc(s->d.q[i], m->inc_per_m, OG_FX_LEN_FRAC) + offset;
        s->fb_inc_s[i] = to_inc(s->d.qd[i], m->inc_per_m, OG_FX_VEL_FRAC);
    }
}

/* Host side: the models, the compiled path and the first feedback. Returns "" or what failed;
 * *periods gets the path's periods (t_f / T + 1). */
static const char *setup(const og_machine *mach, const og_servo_config *c, uint32_t *periods)
{
    og_thesis_circle tc;
    og_traj path;
    og_violation viol;

    if (og_fx_kin_model_init(mach, &model.kin) != OG_OK ||
        og_fx_dyn_model_init(mach, &model.dyn) != OG_OK ||
        og_fx_ctl_params_init(mach, &c->ctl, mach->servo_period_s, &model.ctl) != OG_OK) {
        return "fx bench: the fixed models refused the machine";
    }
    og_thesis_circle_defaults(&tc);
    if (og_traj_thesis_circle(mach, &tc, &path, &viol) != OG_OK ||
        og_fx_traj_compile(&path, &model.traj, model.knots, KNOTS) != OG_OK ||
        og_fx_traj_time_from_s(c->feedforward_lead_periods * mach->servo_period_s, &model.lead) !=
            OG_OK) {
        return "fx bench: the thesis path does not compile";
    }
    model.period = (og_fx_time)model.ctl.period_us << OG_FX_TIME_FRAC;
    if (og_fx_lead_weights(model.period, model.lead, NODES - 1, &model.k, model.w) != OG_OK) {
        return "fx bench: the feedforward's lead is 0 or beyond its kept samples";
    }
    model.inc_per_m = (int64_t)(mach->encoder_inc_per_m + OG_R(0.5));
    *periods = (uint32_t)(path.t_f_s / mach->servo_period_s + OG_R(0.5)) + 1u;

    og_fx_ctl_init(&st.ctl);
    if (og_fx_traj_sample(&model.kin, &model.traj, 0, &st.d) != OG_OK) {
        return "fx bench: the path's start has no joint state";
    }
    /* The nodes of the first k periods but the last, as og_mot_start keeps them. */
    for (uint32_t j = 0; j < (uint32_t)model.k; j++) {
        if (take_node(&model, &st, j) != OG_OK) {
            return "fx bench: the path's first periods have no joint state";
        }
    }
    st.kept = true;
    feedback(&model, &st, 0);
    return "";
}

const char *og_mcu_fx_bench_run(const og_machine *mach, const og_servo_config *c)
{
    uint32_t periods = 0;
    const char *err = setup(mach, c, &periods);
    if (err[0] != '\0') {
        return err;
    }
    for (uint32_t k = 0; k < periods; k++) {
        uint32_t s[SPLIT_N], p[PART_N];
        const int rc = og_mcu_fx_bench_period(&model, &st, k, s);
        og_mcu_fx_bench_parts(&model, &st, k, p);
        if (rc != OG_OK) {
            first_error = errors++ == 0 ? rc : first_error;
        }
        saturated_periods += st.out.saturated[0] || st.out.saturated[1] || st.out.saturated[2];

        const uint32_t all = s[SPLIT_SAMPLES] + s[SPLIT_FEEDBACK] + s[SPLIT_CTL];
        stats_add(&total, all);
        if (all == total.max) {
            max_at_period = k;
        }
        for (int i = 0; i < SPLIT_N; i++) {
            stats_add(&split[i], s[i]);
        }
        for (int i = 0; i < PART_N; i++) {
            stats_add(&part[i], p[i]);
        }
        stats_add(&sample_joint, rest_of(s[SPLIT_SAMPLES], p[PART_PATH]));
        stats_add(&law, rest_of(s[SPLIT_CTL], p[PART_MGD] + p[PART_TERMS] +
                                                  p[PART_FRICTION] + p[PART_TORQUE]));
        feedback(&model, &st, k + 1u);
    }
    return errors == 0 ? "" : "fx bench: og_fx_ctl_step or a sample did not return OG_OK";
}

/* "key": {"mean": ..., "max": ...} (first: no comma before it). */
static void put_stats(og_sbuf *b, const char *key, const fx_stats *s, bool first)
{
    og_sb_puts(b, first ? "\"" : ", \"");
    og_sb_puts(b, key);
    og_sb_puts(b, "\": {\"mean\": ");
    og_sb_putu(b, stats_mean(s));
    og_sb_puts(b, ", \"max\": ");
    og_sb_putu(b, s->max);
    og_sb_putc(b, '}');
}

/* ", "key": value". */
static void put_u(og_sbuf *b, const char *key, uint64_t v)
{
    og_sb_puts(b, ", \"");
    og_sb_puts(b, key);
    og_sb_puts(b, "\": ");
    og_sb_putu(b, v);
}

void og_mcu_fx_bench_json(og_sbuf *b)
{
    og_sb_puts(b, "{\"periods\": ");
    og_sb_putu(b, total.n);
    put_u(b, "insn_per_period_mean", stats_mean(&total));
    put_u(b, "insn_per_period_max", total.max);
    put_u(b, "max_at_period", max_at_period);
    og_sb_puts(b, ", \"split\": {");
    put_stats(b, "samples", &split[SPLIT_SAMPLES], true);
    put_stats(b, "feedback", &split[SPLIT_FEEDBACK], false);
    put_stats(b, "ctl_step", &split[SPLIT_CTL], false);
    og_sb_puts(b, "}, \"split_fine\": {");
    put_stats(b, "sample_path", &part[PART_PATH], true);
    put_stats(b, "sample_joint", &sample_joint, false);
    put_stats(b, "sample_mgi", &part[PART_MGI], false);
    put_stats(b, "mgd_jac", &part[PART_MGD], false);
    put_stats(b, "dyn_terms", &part[PART_TERMS], false);
    put_stats(b, "friction", &part[PART_FRICTION], false);
    put_stats(b, "torque", &part[PART_TORQUE], false);
    put_stats(b, "law", &law, false);
    og_sb_puts(b, "}, \"one_call\": {");
    put_stats(b, "isqrt64", &part[PART_ISQRT], true);
    put_stats(b, "div", &part[PART_DIV], false);
    put_stats(b, "mgd_closed_form", &part[PART_MGD_CLOSED], false);
    put_stats(b, "jac", &part[PART_JAC_ALONE], false);
    og_sb_putc(b, '}');
    put_u(b, "saturated_periods", saturated_periods);
    put_u(b, "errors", errors);
    og_sb_puts(b, ", \"first_error\": ");
    og_sb_puti(b, first_error);
    og_sb_putc(b, '}');
}
