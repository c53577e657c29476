/* mdi.c - manual data input: request lines -> checked plans run by the motion supervisor. */
#include "mdi.h"

#include "og_text.h"

#include <string.h>

/* Tolerance between the held pose and a plan's start (m): the plan starts from the held pose. */
#define START_TOL_M 1e-6

static enum og_mdi_result reply_text(char *reply, size_t n, const char *a, const char *b)
{
    og_sbuf sb;
    og_sb_init(&sb, reply, n);
    og_sb_puts(&sb, a);
    if (b != NULL) {
        og_sb_puts(&sb, b);
    }
    return OG_MDI_REPLIED;
}

void og_mdi_init(og_mdi *md, const og_check_options *opt, const og_gcode_setup *setup)
{
    if (md == NULL) {
        return;
    }
    memset(md, 0, sizeof(*md));
    og_gcode_init(&md->gs, NULL, setup);
    if (opt != NULL) {
        md->opt = *opt;
    } else {
        og_check_options_defaults(&md->opt);
    }
    md->move_client = -1;
    md->stop_client = -1;
}

/* The line without surrounding blanks: start and length. */
static const char *trim(const char *s, size_t len, size_t *out_len)
{
    while (len > 0 && (*s == ' ' || *s == '\t' || *s == '\r' || *s == '\n')) {
        s++;
        len--;
    }
    while (len > 0 && (s[len - 1] == ' ' || s[len - 1] == '\t' || s[len - 1] == '\r' ||
                       s[len - 1] == '\n')) {
        len--;
    }
    *out_len = len;
    return s;
}

int og_mdi_is_status(const char *line, size_t len)
{
    size_t tl;
    const char *t = line != NULL ? trim(line, len, &tl) : NULL;
    return t != NULL && tl == 1 && t[0] == '?';
}

/* A G-code request: interpret, pre-check as a whole program, start. */
static enum og_mdi_result gcode_request(og_mdi *md, og_mot *mo, const og_machine *m, int client,
                                        const char *line, size_t len, char *reply, size_t n)
{
    if (md->move_client >= 0) {
        og_sbuf sb;
        og_sb_init(&sb, reply, n);
        og_sb_puts(&sb, "error: busy: request ");
        og_sb_puti(&sb, md->move_line);
        og_sb_puts(&sb, " is running");
        return OG_MDI_REPLIED;
    }
    if (mo->state != OG_MOT_IDLE) {
        og_sbuf sb;
        og_sb_init(&sb, reply, n);
        og_sb_puts(&sb, "error: busy: ");
        og_sb_puts(&sb, og_mot_state_name(mo->state));
        og_sb_puts(&sb, " (program line ");
        og_sb_puti(&sb, og_mot_line(mo));
        og_sb_puts(&sb, ")");
        return OG_MDI_REPLIED;
    }
    /* The request starts where the machine is held (after a stop, not where the last request
     * ended). */
    og_gcode_set_position(&md->gs, mo->hold_p_m);
    og_gcode_state before = md->gs;
    og_gcode_error ge;
    int nb = 0;
    const int line_no = md->requests + 1;
    if (og_gcode_line(&md->gs, line, len, line_no, md->blocks, OG_MDI_BLOCKS, &nb, &ge) !=
        OG_OK) {
        char msg[OG_MDI_REPLY_MAX];
        og_gcode_error_format(&ge, msg, sizeof(msg));
        md->requests++;
        return reply_text(reply, n, "error: ", msg);
    }
    md->requests++;
    for (int k = 0; k < nb; k++) {
        if (md->blocks[k].kind == OG_GCODE_END) {
            md->gs = before;
            return reply_text(reply, n, "error: M2 and M30 end a program: not an MDI request",
                              NULL);
        }
    }
    if (nb == 0) {
        return reply_text(reply, n, "ok", NULL);
    }
    og_plan_init(&md->plan, md->storage, OG_MDI_BLOCKS + 1);
    int rc = og_program_check(m, md->blocks, (size_t)nb, &md->opt, &md->plan, &md->rep);
    if (rc != OG_OK) {
        md->gs = before;
        og_sbuf sb;
        og_sb_init(&sb, reply, n);
        og_sb_puts(&sb, "error: ");
        if (md->rep.n_violations > 0) {
            char msg[OG_MDI_REPLY_MAX];
            og_check_violation_format(&md->rep.violations[0], msg, sizeof(msg));
            og_sb_puts(&sb, msg);
            int more = md->rep.n_violations - 1 + md->rep.n_dropped;
            if (more > 0) {
                og_sb_puts(&sb, " (and ");
                og_sb_puti(&sb, more);
                og_sb_puts(&sb, " more)");
            }
        } else {
            og_sb_puts(&sb, "the request cannot be planned (");
            og_sb_puti(&sb, rc);
            og_sb_puts(&sb, ")");
        }
        return OG_MDI_REPLIED;
    }
    if (og_mot_start(mo, m, &md->plan, (og_real)START_TOL_M) != OG_OK) {
        md->gs = before;
        return reply_text(reply, n, "error: internal: the plan does not start at the held pose",
                          NULL);
    }
    md->move_client = client;
    md->move_line = line_no;
    return OG_MDI_PENDING;
}

enum og_mdi_result og_mdi_request(og_mdi *md, og_mot *mo, const og_machine *m, int client,
                                  const char *line, size_t len, char *reply, size_t n)
{
    if (md == NULL || mo == NULL || m == NULL || line == NULL || reply == NULL) {
        return reply != NULL ? reply_text(reply, n, "error: internal", NULL) : OG_MDI_REPLIED;
    }
    if (len > OG_MDI_LINE_MAX) {
        return reply_text(reply, n, "error: request longer than 255 bytes", NULL);
    }
    size_t tl;
    const char *t = trim(line, len, &tl);
    if (tl == 1 && t[0] == '!') {
        if (mo->state == OG_MOT_IDLE) {
            return reply_text(reply, n, "ok", NULL);
        }
        if (md->stop_client >= 0) {
            return reply_text(reply, n, "error: busy: a stop is already under way", NULL);
        }
        og_mot_stop(mo);
        md->stop_client = client;
        return OG_MDI_PENDING;
    }
    if (tl == 1 && t[0] == '~') {
        if (og_mot_resume(mo) != OG_OK) {
            return reply_text(reply, n, "error: not paused", NULL);
        }
        return reply_text(reply, n, "ok", NULL);
    }
    return gcode_request(md, mo, m, client, t, tl, reply, n);
}

int og_mdi_settling(const og_mdi *md, const og_mot *mo)
{
    return md != NULL && mo != NULL && mo->state == OG_MOT_IDLE && md->move_client >= 0 &&
           mo->last_end == OG_MOT_END_DONE;
}

int og_mdi_poll(og_mdi *md, const og_mot *mo, bool in_position, int *client, char *reply,
                size_t n)
{
    if (md == NULL || mo == NULL || client == NULL || reply == NULL ||
        mo->state != OG_MOT_IDLE) {
        return 0;
    }
    if (md->move_client >= 0 && mo->last_end == OG_MOT_END_DONE && !in_position) {
        return 0;
    }
    if (md->move_client >= 0) {
        *client = md->move_client;
        md->move_client = -1;
        og_gcode_set_position(&md->gs, mo->hold_p_m);
        if (mo->last_end == OG_MOT_END_DONE) {
            reply_text(reply, n, "ok", NULL);
        } else {
            og_sbuf sb;
            og_sb_init(&sb, reply, n);
            og_sb_puts(&sb, mo->last_end == OG_MOT_END_STOPPED ? "error: stopped: request "
                                                                : "error: motion error: request ");
            og_sb_puti(&sb, md->move_line);
            og_sb_puts(&sb, " ended at x ");
            og_sb_putr(&sb, mo->hold_p_m[0] * 1000);
            og_sb_puts(&sb, " y ");
            og_sb_putr(&sb, mo->hold_p_m[1] * 1000);
            og_sb_puts(&sb, " z ");
            og_sb_putr(&sb, mo->hold_p_m[2] * 1000);
            og_sb_puts(&sb, " mm");
        }
        return 1;
    }
    if (md->stop_client >= 0) {
        *client = md->stop_client;
        md->stop_client = -1;
        reply_text(reply, n, "ok", NULL);
        return 1;
    }
    return 0;
}

int og_mdi_abort(og_mdi *md, const char *why, int *client, char *reply, size_t n)
{
    if (md == NULL || client == NULL || reply == NULL) {
        return 0;
    }
    int *who = md->move_client >= 0 ? &md->move_client
               : md->stop_client >= 0 ? &md->stop_client
                                      : NULL;
    if (who == NULL) {
        return 0;
    }
    *client = *who;
    *who = -1;
    reply_text(reply, n, "error: ", why != NULL ? why : "");
    return 1;
}
