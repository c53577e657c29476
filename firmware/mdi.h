/* mdi.h - manual data input: one G-code line a request, interpreted, planned, pre-checked and
 * run by the motion supervisor; replies as text lines. The transport (og-firmware's Unix socket)
 * and the status request '?' (whose figures belong to the servo loop) are the caller's.
 *
 * Requests (one line, no '\n'):
 *   G-code   a line of the subset of gcode.h, from the pose held now, with the modal state of
 *            the earlier requests (G90/G91, G20/G21, plane, F). Checked as a whole program
 *            (planner.h): refused with "error: ..." before anything moves, or run; its reply
 *            "ok" comes once the motion has ended (og_mdi_poll), "error: stopped ..." when a
 *            '!' ended it first. A line without motion ("G91", a comment) answers "ok" at once.
 *            M2 and M30 are refused (they end programs, not MDI sessions).
 *   !        controlled stop of whatever runs (an MDI move or a program), along its path
 *            (motion.h); "ok" once at rest. Nothing running: "ok" at once.
 *   ~        resume after an M0 pause: "ok", or "error: not paused".
 * One move at a time: a G-code request while another runs gets "error: busy: ...".
 * Clients are the caller's small integer ids; replies carry no '\n'.
 */
#ifndef OG_MDI_H
#define OG_MDI_H

#include "gcode.h"
#include "machine.h"
#include "motion.h"
#include "og_real.h"
#include "planner.h"

#include <stdbool.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Longest request line (bytes, '\n' excluded); longer ones are refused. */
#define OG_MDI_LINE_MAX 255
/* Size of a reply buffer that always holds a whole reply. */
#define OG_MDI_REPLY_MAX 256
/* Most blocks one request may produce (a canned cycle of a few holes). */
#define OG_MDI_BLOCKS 16

/* What og_mdi_request did with a request. */
enum og_mdi_result {
    OG_MDI_REPLIED = 0, /* reply written: send it now */
    OG_MDI_PENDING = 1, /* the reply comes from og_mdi_poll when the motion ends */
};

typedef struct og_mdi {
    og_gcode_state gs;
    og_gcode_block blocks[OG_MDI_BLOCKS];
    og_plan_entry storage[OG_MDI_BLOCKS + 1];
    og_plan plan;
    og_check_report rep;
    og_check_options opt;
    int move_client; /* who waits for the end of the MDI move, -1 none */
    int stop_client; /* who waits for the end of a '!', -1 none */
    int move_line;   /* request number of the running MDI move */
    int requests;    /* G-code requests so far: they are numbered as program lines from 1 */
} og_mdi;

/* A session: no request yet, modal state as og_gcode_init with setup (caller's storage, kept;
 * NULL = defaults), the pre-check options opt (copied; NULL = defaults). */
void og_mdi_init(og_mdi *md, const og_check_options *opt, const og_gcode_setup *setup);

/* 1 when the request line of len bytes is the status request '?' (blanks around it allowed): the
 * caller answers it. */
int og_mdi_is_status(const char *line, size_t len);

/* Handle one request line of len bytes from client (an id >= 0) against the supervisor mo of
 * machine m. Writes a reply to reply (n bytes, NUL-terminated, truncated if needed) and returns
 * OG_MDI_REPLIED, or returns OG_MDI_PENDING (reply untouched). Never fails: bad requests get
 * "error: ..." (NULL arguments: "error: internal"). */
enum og_mdi_result og_mdi_request(og_mdi *md, og_mot *mo, const og_machine *m, int client,
                                  const char *line, size_t len, char *reply, size_t n);

/* Call after each og_mot_step, with in_position telling whether the machine has settled on the
 * desired pose (the caller's following-error test): when a pending request is answered now,
 * writes its reply and *client and returns 1; 0 when there is none. A move that ended is
 * answered "ok" only once in position. Call again until it returns 0 (a stop answers the
 * stopped move, then the '!'). */
int og_mdi_poll(og_mdi *md, const og_mot *mo, bool in_position, int *client, char *reply,
                size_t n);

/* 1 when a move has ended and waits to be in position (og_mdi_poll holds its "ok"). */
int og_mdi_settling(const og_mdi *md, const og_mot *mo);

/* Answer the next pending request "error: why" (the servo faulted, the machine did not settle);
 * returns 1 with *client set, 0 when none waits. Call until 0. */
int og_mdi_abort(og_mdi *md, const char *why, int *client, char *reply, size_t n);

#ifdef __cplusplus
}
#endif

#endif
