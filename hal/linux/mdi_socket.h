/* mdi_socket.h - the MDI transport: a Unix stream socket (mode 0660) carrying one request line
 * per '\n' and one reply line per request, polled without blocking from the servo loop.
 *
 * Up to HAL_MDI_MAX_CLIENTS clients at once. A request line longer than OG_MDI_LINE_MAX bytes is
 * delivered as an overlong marker (hal_mdi_request.overlong) and the rest of it discarded, so the
 * core refuses it. Replies are queued per client and written without blocking; a client whose
 * reply queue overflows, or that hangs up, is dropped. Nothing here blocks or allocates.
 * Functions return 0 (or a count) on success and a negative errno on failure.
 */
#ifndef HAL_MDI_SOCKET_H
#define HAL_MDI_SOCKET_H

#include <stdbool.h>
#include <stddef.h>

#include "firmware/mdi.h"

#ifdef __cplusplus
extern "C" {
#endif

#define HAL_MDI_MAX_CLIENTS 4
/* Bytes of queued replies one client may hold before it is dropped. */
#define HAL_MDI_OUT_MAX 8192
/* Longest socket path (sun_path, NUL included). */
#define HAL_MDI_PATH_MAX 108

typedef struct hal_mdi_client {
    int fd; /* -1: free slot */
    char in[4 * (OG_MDI_LINE_MAX + 1)]; /* received, not yet taken */
    size_t n_in;
    bool skip; /* the rest of an overlong line (already delivered): discard to its '\n' */
    char out[HAL_MDI_OUT_MAX];
    size_t n_out;
} hal_mdi_client;

typedef struct hal_mdi {
    int listen_fd;
    char path[HAL_MDI_PATH_MAX];
    hal_mdi_client c[HAL_MDI_MAX_CLIENTS];
    unsigned long accepted, dropped;
} hal_mdi;

/* One request line: its client's slot and the text (no '\n', NUL-terminated). */
typedef struct hal_mdi_request {
    int client;
    bool overlong; /* longer than OG_MDI_LINE_MAX: text holds its first OG_MDI_LINE_MAX bytes */
    char text[OG_MDI_LINE_MAX + 1];
    size_t len;
} hal_mdi_request;

/* Listen on path (a stale socket file nobody listens on is replaced), mode 0660. Returns 0,
 * -ENAMETOOLONG (path longer than HAL_MDI_PATH_MAX - 1), -EADDRINUSE (a server answers there, or
 * path is some other file), or the failing call's -errno; on failure nothing stays open. */
int hal_mdi_open(hal_mdi *s, const char *path);

/* Accept waiting clients, read what they sent, and return the next complete request: 1 with *r
 * filled, 0 when none is complete. Flushes queued replies. Never blocks. Returns a negative
 * errno only when the listening socket fails. */
int hal_mdi_poll(hal_mdi *s, hal_mdi_request *r);

/* Queue text + '\n' for client and try to write it. Returns 0, -ENOTCONN (no such client now),
 * -ENOBUFS (its queue overflowed: the client is dropped). */
int hal_mdi_reply(hal_mdi *s, int client, const char *text);

/* Clients connected now. */
int hal_mdi_clients(const hal_mdi *s);

/* Try to write every queued reply for up to timeout_ms (before closing). */
void hal_mdi_flush(hal_mdi *s, int timeout_ms);

/* Close every client and the listening socket, remove the socket file. */
void hal_mdi_close(hal_mdi *s);

#ifdef __cplusplus
}
#endif

#endif
