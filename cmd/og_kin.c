/* og-kin - command-line access to the core models: mgi, mgd, jac, dyn, path, peaks.
 * Numbers in SI units, printed with %.17g. Bad or unreachable input: exit 1, one line on stderr. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "firmware/dynamics.h"
#include "firmware/kinematics.h"
#include "firmware/trajectory.h"
#include "hal/linux/og_config.h"
#include "hal/linux/og_report.h"

static const char usage[] =
    "usage: og-kin [--config FILE] COMMAND ARGS\n"
    "  mgi X Y Z                    joint positions Q1 Q2 Q3 (m) of the platform point (m)\n"
    "  mgd Q1 Q2 Q3                 platform point X Y Z (m) of the joint positions (m)\n"
    "  jac X Y Z                    the three rows of J = dp/dq at the platform point\n"
    "  dyn Q1 Q2 Q3 QD1 QD2 QD3 QDD1 QDD2 QDD3\n"
    "                               joint forces F1 F2 F3 (N): inverse dynamics, gravity, friction\n"
    "  path thesis-circle [--duration S]\n"
    "                               CSV of the thesis path at the servo period (default: its t_f)\n"
    "  peaks thesis-circle          peak joint speed, acceleration and force per axis\n";

static int die(const char *fmt, const char *a, const char *b)
{
    fprintf(stderr, "og-kin: ");
    fprintf(stderr, fmt, a, b);
    fputc('\n', stderr);
    return 1;
}

/* Parse argv[0..n-1] as finite numbers; names the bad argument. */
static int parse_numbers(const char *cmd, char **argv, int n, og_real *out)
{
    for (int i = 0; i < n; i++) {
        char *end;
        errno = 0;
        double v = strtod(argv[i], &end);
        if (end == argv[i] || *end != '\0' || errno == ERANGE || !isfinite(v)) {
            fprintf(stderr, "og-kin: %s: argument %d '%s' is not a finite number\n", cmd, i + 1,
                    argv[i]);
            return -1;
        }
        out[i] = (og_real)v;
    }
    return 0;
}

static int reject(const char *cmd, const char *what, const og_real x[3], int err,
                  const og_violation *v)
{
    char msg[256];
    og_report_violation(msg, sizeof(msg), err, v);
    fprintf(stderr, "og-kin: %s: %s (%.9g, %.9g, %.9g): %s\n", cmd, what, (double)x[0],
            (double)x[1], (double)x[2], msg);
    return 1;
}

static void print3(const og_real v[3])
{
    printf("%.17g %.17g %.17g\n", (double)v[0], (double)v[1], (double)v[2]);
}

static int cmd_mgi(const og_machine *m, char **argv)
{
    og_real p[3], q[3];
    og_violation v;
    if (parse_numbers("mgi", argv, 3, p) != 0) {
        return 1;
    }
    int err = og_kin_check_pose(m, p, &v);
    if (err == OG_OK) {
        err = og_kin_mgi(m, p, q);
        v.constraint = OG_CONSTRAINT_NONE;
    }
    if (err != OG_OK) {
        return reject("mgi", "p =", p, err, &v);
    }
    print3(q);
    return 0;
}

static int cmd_mgd(const og_machine *m, char **argv)
{
    og_real p[3], q[3];
    og_violation v;
    if (parse_numbers("mgd", argv, 3, q) != 0) {
        return 1;
    }
    int err = og_kin_check_joints(m, q, &v);
    if (err == OG_OK) {
        err = og_kin_mgd(m, q, p);
        v.constraint = OG_CONSTRAINT_NONE;
    }
    if (err != OG_OK) {
        return reject("mgd", "q =", q, err, &v);
    }
    print3(p);
    return 0;
}

static int cmd_jac(const og_machine *m, char **argv)
{
    og_real p[3], q[3], j[3][3];
    og_violation v;
    if (parse_numbers("jac", argv, 3, p) != 0) {
        return 1;
    }
    int err = og_kin_check_pose(m, p, &v);
    v.constraint = err == OG_OK ? OG_CONSTRAINT_NONE : v.constraint;
    if (err == OG_OK && (err = og_kin_mgi(m, p, q)) == OG_OK) {
        err = og_kin_jac(m, p, q, j);
    }
    if (err != OG_OK) {
        return reject("jac", "p =", p, err, &v);
    }
    for (int r = 0; r < 3; r++) {
        print3(j[r]);
    }
    return 0;
}

static int cmd_dyn(const og_machine *m, char **argv)
{
    og_real x[9], f[3];
    og_violation v;
    if (parse_numbers("dyn", argv, 9, x) != 0) {
        return 1;
    }
    int err = og_kin_check_joints(m, x, &v);
    if (err == OG_OK) {
        err = og_dyn_inverse(m, x, x + 3, x + 6, f);
        v.constraint = OG_CONSTRAINT_NONE;
    }
    if (err != OG_OK) {
        return reject("dyn", "q =", x, err, &v);
    }
    print3(f);
    return 0;
}

/* One sample of the thesis path with its inverse-dynamics force. */
static int path_sample(const og_machine *m, const og_traj *t, og_real t_s, og_traj_sample *s,
                       og_real f[3])
{
    int err = og_traj_sample_at(m, t, t_s, s);
    if (err == OG_OK) {
        err = og_dyn_inverse(m, s->q_m, s->qd_m_s, s->qdd_m_s2, f);
    }
    return err;
}

static int cmd_path(const og_config *c, int argc, char **argv, int peaks_only)
{
    const og_machine *m = &c->machine;
    const char *cmd = peaks_only ? "peaks" : "path";
    if (argc < 1 || strcmp(argv[0], "thesis-circle") != 0) {
        return die("%s: unknown path '%s' (known: thesis-circle)", cmd, argc < 1 ? "" : argv[0]);
    }
    og_traj t;
    og_violation v;
    int err = og_traj_thesis_circle(m, &c->circle, &t, &v);
    if (err != OG_OK) {
        char msg[256];
        og_report_violation(msg, sizeof(msg), err, &v);
        return die("%s: thesis-circle: %s", cmd, msg);
    }
    og_real duration = t.t_f_s;
    if (argc == 3 && strcmp(argv[1], "--duration") == 0) {
        if (parse_numbers(cmd, argv + 2, 1, &duration) != 0) {
            return 1;
        }
        if (!(duration > 0 && duration <= 3600)) {
            return die("%s: --duration '%s' must be in (0, 3600] s", cmd, argv[2]);
        }
    } else if (argc != 1) {
        return die("%s: unexpected argument '%s'", cmd, argv[1]);
    }

    const double period = (double)m->servo_period_s;
    const long n = lround((double)duration / period);
    double peak_qd[3] = {0}, peak_qdd[3] = {0}, peak_f[3] = {0}, peak_v = 0;
    double t_qd[3] = {0}, t_qdd[3] = {0}, t_f[3] = {0};
    if (!peaks_only) {
        printf("t_s,px_m,py_m,pz_m,q1_m,q2_m,q3_m,qd1_m_s,qd2_m_s,qd3_m_s,qdd1_m_s2,qdd2_m_s2,"
               "qdd3_m_s2,force1_n,force2_n,force3_n,pdx_m_s,pdy_m_s,pdz_m_s\n");
    }
    for (long k = 0; k <= n; k++) {
        og_traj_sample s;
        og_real f[3];
        double ts = (double)k * period;
        if ((err = path_sample(m, &t, (og_real)ts, &s, f)) != OG_OK) {
            return die("%s: thesis-circle: %s", cmd, og_strerror(err));
        }
        if (!peaks_only) {
            printf("%.17g", ts);
            const og_real *cols[] = {s.p_m, s.q_m, s.qd_m_s, s.qdd_m_s2, f, s.pd_m_s};
            for (size_t c3 = 0; c3 < sizeof(cols) / sizeof(cols[0]); c3++) {
                for (int i = 0; i < 3; i++) {
                    printf(",%.17g", (double)cols[c3][i]);
                }
            }
            putchar('\n');
            continue;
        }
        double v2 = 0;
        for (int i = 0; i < 3; i++) {
            v2 += (double)(s.pd_m_s[i] * s.pd_m_s[i]);
            if (fabs((double)s.qd_m_s[i]) > peak_qd[i]) {
                peak_qd[i] = fabs((double)s.qd_m_s[i]);
                t_qd[i] = ts;
            }
            if (fabs((double)s.qdd_m_s2[i]) > peak_qdd[i]) {
                peak_qdd[i] = fabs((double)s.qdd_m_s2[i]);
                t_qdd[i] = ts;
            }
            if (fabs((double)f[i]) > peak_f[i]) {
                peak_f[i] = fabs((double)f[i]);
                t_f[i] = ts;
            }
        }
        peak_v = fmax(peak_v, sqrt(v2));
    }
    if (peaks_only) {
        printf("thesis path: %.4g s of motion, %ld samples at %.6g s, peak tool speed %.4f m/s\n",
               (double)t.t_f_s, n + 1, period, peak_v);
        printf("axis  peak |qd| (m/s) at t (s)   peak |qdd| (m/s^2) at t (s)   peak |F| (N) at "
               "t (s)\n");
        for (int i = 0; i < 3; i++) {
            printf("%c     %-9.4f       %-6.3f     %-9.4f            %-6.3f        %-9.2f    "
                   "%-6.3f\n",
                   og_report_axis(i), peak_qd[i], t_qd[i], peak_qdd[i], t_qdd[i], peak_f[i],
                   t_f[i]);
        }
        printf("limits: %.4g m/s, %.4g m/s^2, %.6g N\n", (double)m->qd_max_m_s[0],
               (double)m->qdd_max_m_s2[0], (double)og_machine_force_limit_n(m));
    }
    return 0;
}

int main(int argc, char **argv)
{
    og_config cfg;
    og_config_defaults(&cfg);
    int a = 1;
    if (a < argc && strcmp(argv[a], "--config") == 0) {
        if (a + 1 >= argc) {
            return die("%s%s", "--config needs a file", "");
        }
        char err[512];
        if (og_config_load(argv[a + 1], &cfg, err, sizeof(err)) != 0) {
            return die("%s%s", err, "");
        }
        a += 2;
    }
    if (a >= argc || strcmp(argv[a], "--help") == 0 || strcmp(argv[a], "-h") == 0) {
        fputs(usage, a >= argc ? stderr : stdout);
        return a >= argc ? 2 : 0;
    }
    const char *cmd = argv[a];
    int nargs = argc - a - 1;
    char **args = argv + a + 1;
    struct {
        const char *name;
        int nargs;
        int (*fn)(const og_machine *, char **);
    } fixed[] = {{"mgi", 3, cmd_mgi}, {"mgd", 3, cmd_mgd}, {"jac", 3, cmd_jac}, {"dyn", 9, cmd_dyn}};
    for (size_t i = 0; i < sizeof(fixed) / sizeof(fixed[0]); i++) {
        if (strcmp(cmd, fixed[i].name) == 0) {
            if (nargs != fixed[i].nargs) {
                fprintf(stderr, "og-kin: %s takes %d numbers, got %d (og-kin --help)\n", cmd,
                        fixed[i].nargs, nargs);
                return 1;
            }
            return fixed[i].fn(&cfg.machine, args);
        }
    }
    if (strcmp(cmd, "path") == 0 || strcmp(cmd, "peaks") == 0) {
        return cmd_path(&cfg, nargs, args, strcmp(cmd, "peaks") == 0);
    }
    fprintf(stderr, "og-kin: unknown command '%s' (og-kin --help)\n", cmd);
    return 1;
}
