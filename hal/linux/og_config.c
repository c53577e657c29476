/* og_config.c - INI configuration loader (inih): table of keys, strict numbers, ranges. */
#include "og_config.h"

#include <errno.h>
#include <ini.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "firmware/control.h"
#include "firmware/servo.h"

#define OG_PI_D 3.14159265358979323846

/* One configuration key: where it goes, how many values, its range and unit scale. */
struct key {
    const char *section;
    const char *name;
    size_t offset; /* into og_config */
    int count;     /* 1 scalar, 3 per-axis vector (one value is copied to all three) */
    double min, max;
    double scale; /* stored = value * scale (unit conversion) */
    int integer;  /* 1: an int field, whole numbers only */
};

#define K(sec, name, field, n, lo, hi, sc) {sec, name, offsetof(og_config, field), n, lo, hi, sc, 0}
/* An integer key (whole numbers only). */
#define KI(sec, name, field, lo, hi) {sec, name, offsetof(og_config, field), 1, lo, hi, 1.0, 1}
/* A per-axis integer key (int[3]). */
#define KI3(sec, name, field, lo, hi) {sec, name, offsetof(og_config, field), 3, lo, hi, 1.0, 1}

static const struct key keys[] = {
    K("geometry", "leg_length_m", machine.leg_length_m, 1, 0.05, 10.0, 1.0),
    K("geometry", "workspace_min_m", machine.workspace_min_m, 3, -10.0, 10.0, 1.0),
    K("geometry", "workspace_max_m", machine.workspace_max_m, 3, -10.0, 10.0, 1.0),
    K("geometry", "transmission_min", machine.transmission_min, 1, 0.01, 1.0, 1.0),
    K("geometry", "transmission_max", machine.transmission_max, 1, 1.0, 100.0, 1.0),
    K("joints", "q_min_m", machine.q_min_m, 3, 0.0, 20.0, 1.0),
    K("joints", "q_max_m", machine.q_max_m, 3, 0.0, 20.0, 1.0),
    K("joints", "qd_max_m_s", machine.qd_max_m_s, 3, 1e-3, 100.0, 1.0),
    K("joints", "qdd_max_m_s2", machine.qdd_max_m_s2, 3, 1e-3, 1000.0, 1.0),
    K("dynamics", "carriage_mass_kg", machine.carriage_mass_kg, 3, 1e-3, 1e4, 1.0),
    K("dynamics", "leg_mass_kg", machine.leg_mass_kg, 3, 0.0, 1e4, 1.0),
    K("dynamics", "platform_mass_kg", machine.platform_mass_kg, 1, 1e-3, 1e4, 1.0),
    K("dynamics", "gravity_m_s2", machine.gravity_m_s2, 3, -100.0, 100.0, 1.0),
    K("dynamics", "viscous_n_s_m", machine.viscous_n_s_m, 3, 0.0, 1e6, 1.0),
    K("dynamics", "coulomb_n", machine.coulomb_n, 3, 0.0, 1e5, 1.0),
    K("dynamics", "coulomb_smooth_m_s", machine.coulomb_smooth_m_s, 1, 1e-6, 1.0, 1.0),
    K("drive", "rated_force_n", machine.rated_force_n, 1, 1.0, 1e6, 1.0),
    K("drive", "force_max_permille", machine.force_max_permille, 1, 1.0, 32767.0, 1.0),
    K("drive", "encoder_inc_per_mm", machine.encoder_inc_per_m, 1, 1.0, 1e6, 1000.0),
    K("servo", "period_us", machine.servo_period_s, 1, 100.0, 100000.0, 1e-6),
    K("servo", "omega_rad_s", omega_rad_s, 1, 1.0, 2000.0, 1.0),
    K("servo", "saturation_budget_s", sat_budget_s, 1, 0.0, 60.0, 1.0),
    K("servo", "feedforward_lead_periods", feedforward_lead_periods, 1, 0.0, 10.0, 1.0),
    KI("servo", "restore_integral", restore_integral, 0, 1),
    K("servo", "following_error_max_m", following_error_max_m, 1, 1e-6, 0.1, 1.0),
    KI("servo", "tpdo_missing_max", tpdo_missing_max, 1, 1000),
    KI("servo", "overrun_fault_periods", overrun_fault_periods, 1, 100000),
    KI("servo", "heartbeat_timeout_ms", heartbeat_timeout_ms, 200, 60000),
    K("servo", "stop_force_max_permille", stop_force_max_permille, 3, 0.0, 32767.0, 1.0),
    KI3("servo", "stop_zero_torque", stop_zero_torque, 0, 1),
    K("path.thesis_circle", "centre_m", circle.centre_m, 3, -10.0, 10.0, 1.0),
    K("path.thesis_circle", "radius_m", circle.radius_m, 1, 1e-4, 10.0, 1.0),
    K("path.thesis_circle", "angle0_deg", circle.angle0_rad, 1, -360.0, 360.0, OG_PI_D / 180),
    K("path.thesis_circle", "sweep_deg", circle.sweep_rad, 1, -3600.0, 3600.0, OG_PI_D / 180),
    K("path.thesis_circle", "duration_s", circle.t_f_s, 1, 0.0, 3600.0, 1.0),
    K("work_offsets", "g54_m", work_offset_m[0], 3, -10.0, 10.0, 1.0),
    K("work_offsets", "g55_m", work_offset_m[1], 3, -10.0, 10.0, 1.0),
    K("work_offsets", "g56_m", work_offset_m[2], 3, -10.0, 10.0, 1.0),
    K("work_offsets", "g57_m", work_offset_m[3], 3, -10.0, 10.0, 1.0),
    K("work_offsets", "g58_m", work_offset_m[4], 3, -10.0, 10.0, 1.0),
    K("work_offsets", "g59_m", work_offset_m[5], 3, -10.0, 10.0, 1.0),
    K("work_offsets", "g59_1_m", work_offset_m[6], 3, -10.0, 10.0, 1.0),
    K("work_offsets", "g59_2_m", work_offset_m[7], 3, -10.0, 10.0, 1.0),
    K("work_offsets", "g59_3_m", work_offset_m[8], 3, -10.0, 10.0, 1.0),
    K("program", "min_feed_mm_min", min_feed_m_s, 1, 0.0, 1e6, 1.0 / 60000.0),
};

#define NKEYS (sizeof(keys) / sizeof(keys[0]))

size_t og_config_key_count(void)
{
    return NKEYS;
}

const char *og_config_key(size_t i, const char **section, int *count)
{
    if (i >= NKEYS) {
        return NULL;
    }
    if (section != NULL) {
        *section = keys[i].section;
    }
    if (count != NULL) {
        *count = keys[i].count;
    }
    return keys[i].name;
}

void og_config_defaults(og_config *c)
{
    memset(c, 0, sizeof(*c));
    og_machine_defaults(&c->machine);
    og_thesis_circle_defaults(&c->circle);
    c->omega_rad_s = 50;
    c->sat_budget_s = 0.2;
    c->feedforward_lead_periods = 1.5;
    c->restore_integral = 1;
    c->following_error_max_m = 1e-3;
    c->spindle_external = 1;
    c->min_feed_m_s = (og_real)(1.0 / 60000.0);
    c->max_duration_s = 86400;
    c->tpdo_missing_max = 3;
    c->overrun_fault_periods = 3;
    c->heartbeat_timeout_ms = 300;
    for (int i = 0; i < 3; i++) {
        c->stop_force_max_permille[i] = 400;
        c->stop_zero_torque[i] = 0;
    }
}

/* Parser state: the copy being filled, the first error, the keys already seen, the INI's
 * path (tool tables are relative to its folder). */
struct parse {
    og_config cfg;
    char msg[512];
    int failed;
    unsigned char seen[NKEYS + 3];
    const char *path;
};

static int fail(struct parse *ps, const char *fmt, const char *section, const char *name,
                const char *value, const char *reason)
{
    if (!ps->failed) {
        snprintf(ps->msg, sizeof(ps->msg), fmt, section, name, value, reason);
        ps->failed = 1;
    }
    return 0;
}

/* Parse one strict decimal number (whole token, finite). */
static int parse_number(const char *s, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (end == s || errno == ERANGE || !isfinite(v)) {
        return -1;
    }
    *out = v;
    return (int)(end - s);
}

/* The keys with a word or a file as value: 1 handled (or failed), 0 not one of them. */
static int special_key(struct parse *ps, const char *section, const char *name, const char *value,
                       int *rc)
{
    const char *fmt = "[%s] %s = '%s': %s";
    int k;
    if (strcmp(section, "spindle") == 0 && strcmp(name, "mode") == 0) {
        k = 0;
    } else if (strcmp(section, "tools") == 0 && strcmp(name, "table") == 0) {
        k = 1;
    } else if (strcmp(section, "program") == 0 && strcmp(name, "max_duration_s") == 0) {
        k = 2;
    } else {
        return 0;
    }
    if (ps->seen[NKEYS + k]) {
        *rc = fail(ps, fmt, section, name, value, "duplicate key");
        return 1;
    }
    ps->seen[NKEYS + k] = 1;
    *rc = 1;
    if (k == 0) {
        if (strcmp(value, "none") == 0) {
            ps->cfg.spindle_external = 0;
        } else if (strcmp(value, "external") == 0) {
            ps->cfg.spindle_external = 1;
        } else {
            *rc = fail(ps, fmt, section, name, value, "expects none or external");
        }
    } else if (k == 2) {
        double v;
        int used = parse_number(value, &v);
        if (used < 0 || value[used] != '\0') {
            *rc = fail(ps, fmt, section, name, value, "not a number");
        } else if (v < 0 || v > 1e7) {
            *rc = fail(ps, fmt, section, name, value, "out of range [0, 1e+07]");
        } else {
            ps->cfg.max_duration_s = v;
        }
    } else {
        char path[sizeof ps->cfg.tool_table];
        const char *slash = strrchr(ps->path, '/');
        if (value[0] == '\0') {
            *rc = fail(ps, fmt, section, name, value, "no file named");
            return 1;
        }
        int len = value[0] == '/' || slash == NULL
                      ? snprintf(path, sizeof path, "%s", value)
                      : snprintf(path, sizeof path, "%.*s/%s", (int)(slash - ps->path), ps->path,
                                 value);
        if (len < 0 || (size_t)len >= sizeof path) {
            *rc = fail(ps, fmt, section, name, value, "path too long");
            return 1;
        }
        char err[256];
        if (og_config_load_tools(path, ps->cfg.tools, OG_CONFIG_MAX_TOOLS, &ps->cfg.n_tools, err,
                                 sizeof err) != 0) {
            *rc = fail(ps, fmt, section, name, value, err);
            return 1;
        }
        memcpy(ps->cfg.tool_table, path, (size_t)len + 1);
    }
    return 1;
}

static int handler(void *user, const char *section, const char *name, const char *value)
{
    struct parse *ps = user;
    const char *fmt = "[%s] %s = '%s': %s";
    int src;
    if (special_key(ps, section, name, value, &src)) {
        return src;
    }

    for (size_t k = 0; k < NKEYS; k++) {
        const struct key *key = &keys[k];
        if (strcmp(section, key->section) != 0 || strcmp(name, key->name) != 0) {
            continue;
        }
        if (ps->seen[k]) {
            return fail(ps, fmt, section, name, value, "duplicate key");
        }
        ps->seen[k] = 1;

        double v[3];
        int n = 0;
        const char *s = value;
        while (*s != '\0') {
            while (*s == ' ' || *s == '\t' || *s == ',') {
                s++;
            }
            if (*s == '\0') {
                break;
            }
            if (n == 3) {
                return fail(ps, fmt, section, name, value, "too many numbers");
            }
            int used = parse_number(s, &v[n]);
            if (used < 0 || (s[used] != '\0' && s[used] != ' ' && s[used] != '\t' &&
                             s[used] != ',')) {
                return fail(ps, fmt, section, name, value, "not a number");
            }
            s += used;
            n++;
        }
        if (n == 0) {
            return fail(ps, fmt, section, name, value, "no value");
        }
        if (key->count == 1 && n != 1) {
            return fail(ps, fmt, section, name, value, "expects one number");
        }
        if (key->count == 3 && n == 2) {
            return fail(ps, fmt, section, name, value, "expects one or three numbers (x y z)");
        }
        for (int i = 0; i < n; i++) {
            if (v[i] < key->min || v[i] > key->max) {
                char reason[96];
                snprintf(reason, sizeof(reason), "out of range [%g, %g]", key->min, key->max);
                return fail(ps, fmt, section, name, value, reason);
            }
        }
        if (key->integer) {
            int *idst = (int *)((char *)&ps->cfg + key->offset);
            for (int i = 0; i < n; i++) {
                if (v[i] != floor(v[i])) {
                    return fail(ps, fmt, section, name, value, "expects a whole number");
                }
            }
            for (int i = 0; i < key->count; i++) {
                idst[i] = (int)v[n == 1 ? 0 : i];
            }
            return 1;
        }
        og_real *dst = (og_real *)((char *)&ps->cfg + key->offset);
        for (int i = 0; i < key->count; i++) {
            dst[i] = (og_real)(v[n == 1 ? 0 : i] * key->scale);
        }
        return 1;
    }

    for (size_t k = 0; k < NKEYS; k++) {
        if (strcmp(section, keys[k].section) == 0) {
            return fail(ps, fmt, section, name, value, "unknown key");
        }
    }
    if (strcmp(section, "spindle") == 0 || strcmp(section, "tools") == 0) {
        return fail(ps, fmt, section, name, value, "unknown key");
    }
    return fail(ps, fmt, section, name, value, "unknown section");
}

int og_config_load(const char *path, og_config *c, char *err, size_t err_len)
{
    struct parse parse;
    struct parse *ps = &parse;
    memset(ps, 0, sizeof(*ps));
    ps->cfg = *c;
    ps->path = path;

    FILE *f = fopen(path, "r");
    if (f == NULL) {
        int e = errno;
        snprintf(err, err_len, "%s: cannot open: %s", path, strerror(e));
        return -e;
    }
    int line = ini_parse_file(f, handler, ps);
    fclose(f);

    int rc = 0;
    const char *field = NULL;
    if (line != 0) {
        snprintf(err, err_len, "%s:%d: %s", path, line, ps->failed ? ps->msg : "syntax error");
        rc = -EINVAL;
    } else if (og_machine_validate(&ps->cfg.machine, &field) != OG_OK) {
        snprintf(err, err_len, "%s: machine field %s is inconsistent with the others", path,
                 field);
        rc = -EINVAL;
    } else {
        /* The thesis path must be a legal motion on this machine. */
        og_traj t;
        og_violation v;
        int terr = og_traj_thesis_circle(&ps->cfg.machine, &ps->cfg.circle, &t, &v);
        if (terr != OG_OK) {
            snprintf(err, err_len,
                     "%s: [path.thesis_circle] is not a legal motion: %s (%s, axis %d, value %g, "
                     "limit %g, at t = %g s)",
                     path, og_strerror(terr), og_constraint_name(v.constraint), v.axis,
                     (double)v.value, (double)v.limit, (double)v.t_s);
            rc = -EINVAL;
        }
    }
    if (rc == 0) {
        /* The servo path's own constants (the fixed-point build's formats). */
        og_servo_config sc;
        const char *what = NULL;
        og_config_servo(&ps->cfg, &sc);
        if (og_servo_config_prepare(&ps->cfg.machine, &sc, &what) != OG_OK) {
            snprintf(err, err_len, "%s: %s does not fit the fixed-point servo path "
                     "(docs/fixed-point.md)", path, what);
            rc = -EINVAL;
        }
    }
    if (rc == 0) {
        *c = ps->cfg;
    }
    return rc;
}

void og_config_gcode_setup(const og_config *c, og_gcode_setup *s)
{
    og_gcode_setup_defaults(s);
    memcpy(s->work_offset_m, c->work_offset_m, sizeof s->work_offset_m);
    s->tools = c->n_tools > 0 ? c->tools : NULL;
    s->n_tools = c->n_tools;
    s->spindle_external = c->spindle_external;
    s->min_feed_m_s = c->min_feed_m_s;
}

/* One word of a tool table line: letter and number; 0 ok, -1 malformed. */
static int tool_word(const char **s, char *letter, double *v)
{
    while (**s == ' ' || **s == '\t') {
        (*s)++;
    }
    char c = **s;
    if (c >= 'a' && c <= 'z') {
        c = (char)(c - 'a' + 'A');
    }
    if (c < 'A' || c > 'Z') {
        return -1;
    }
    *letter = c;
    (*s)++;
    int used = parse_number(*s, v);
    if (used <= 0) {
        return -1;
    }
    *s += used;
    return 0;
}

int og_config_load_tools(const char *path, og_gcode_tool *tools, size_t cap, size_t *n, char *err,
                         size_t err_len)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        int e = errno;
        snprintf(err, err_len, "%s: cannot open: %s", path, strerror(e));
        return -e;
    }
    char line[512];
    size_t count = 0;
    int lineno = 0, rc = 0;
    while (rc == 0 && fgets(line, sizeof line, f) != NULL) {
        lineno++;
        char *semi = strchr(line, ';');
        if (semi != NULL) {
            *semi = '\0';
        }
        line[strcspn(line, "\r\n")] = '\0';
        const char *s = line;
        og_gcode_tool t = {-1, 0, 0};
        int have_z = 0;
        while (rc == 0) {
            while (*s == ' ' || *s == '\t') {
                s++;
            }
            if (*s == '\0') {
                break;
            }
            const char *at = s;
            char letter;
            double v;
            if (tool_word(&s, &letter, &v) != 0) {
                snprintf(err, err_len, "%s:%d: '%.20s': not a word (letter and number)", path,
                         lineno, at);
                rc = -EINVAL;
            } else if (letter == 'T') {
                if (v != floor(v) || v < 1 || v > 99999) {
                    snprintf(err, err_len, "%s:%d: T '%g': a tool number is 1..99999", path, lineno,
                             v);
                    rc = -EINVAL;
                }
                t.number = (int)v;
            } else if (letter == 'Z' || letter == 'D') {
                if (fabs(v) > 10000) {
                    snprintf(err, err_len, "%s:%d: %c '%g': beyond 10000 mm", path, lineno, letter,
                             v);
                    rc = -EINVAL;
                } else if (letter == 'Z') {
                    t.length_m = (og_real)(v / 1000.0);
                    have_z = 1;
                } else {
                    t.diameter_m = (og_real)(v / 1000.0);
                }
            } else if (letter != 'P') {
                snprintf(err, err_len,
                         "%s:%d: %c '%g': only T, P, Z (length, mm) and D (diameter, mm) are read",
                         path, lineno, letter, v);
                rc = -EINVAL;
            }
        }
        if (rc != 0 || s == line) {
            continue;
        }
        if (t.number < 0) {
            if (line[0] != '\0' && strspn(line, " \t") != strlen(line)) {
                snprintf(err, err_len, "%s:%d: a tool line needs its T number", path, lineno);
                rc = -EINVAL;
            }
            continue;
        }
        if (!have_z) {
            snprintf(err, err_len, "%s:%d: T%d: no length Z", path, lineno, t.number);
            rc = -EINVAL;
            continue;
        }
        for (size_t k = 0; k < count; k++) {
            if (tools[k].number == t.number) {
                snprintf(err, err_len, "%s:%d: T%d: tool listed twice", path, lineno, t.number);
                rc = -EINVAL;
            }
        }
        if (rc == 0 && count >= cap) {
            snprintf(err, err_len, "%s:%d: more than %zu tools", path, lineno, cap);
            rc = -EINVAL;
        }
        if (rc == 0) {
            tools[count++] = t;
        }
    }
    fclose(f);
    if (rc == 0) {
        *n = count;
    }
    return rc;
}

void og_config_servo(const og_config *c, og_servo_config *s)
{
    og_servo_config_defaults(&c->machine, c->omega_rad_s, c->sat_budget_s, s);
    s->feedforward_lead_periods = c->feedforward_lead_periods;
    s->ctl.restore_integral = c->restore_integral != 0;
    s->following_error_max_m = c->following_error_max_m;
    s->tpdo_missing_max = (unsigned)c->tpdo_missing_max;
    for (int i = 0; i < 3; i++) {
        s->stop_force_max_n[i] =
            c->machine.rated_force_n * c->stop_force_max_permille[i] / (og_real)1000;
        s->stop_zero[i] = c->stop_zero_torque[i] != 0;
    }
    og_servo_config_prepare(&c->machine, s, NULL);
}
