/* co_sdo.h - the SDO client of one node and what runs on it (part of canopen.h): expedited and
 * segmented transfers, configuration scripts of expedited writes, the writes that configure a PDO.
 *
 * Time is passed in as uint32_t microseconds (comparisons on the difference now - then); the
 * requests go to an og_co_tx (co_codec.h).
 */
#ifndef OG_CO_SDO_H
#define OG_CO_SDO_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "co_codec.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- SDO client ------------------------------------------------------------------------------ */

/* Common abort codes (CiA 301 §7.2.4.3.17). */
#define OG_CO_ABORT_TOGGLE 0x05030000u
#define OG_CO_ABORT_TIMEOUT 0x05040000u
#define OG_CO_ABORT_COMMAND 0x05040001u
#define OG_CO_ABORT_NO_MEMORY 0x05040005u
#define OG_CO_ABORT_UNSUPPORTED 0x06010000u
#define OG_CO_ABORT_WRITE_ONLY 0x06010001u
#define OG_CO_ABORT_READ_ONLY 0x06010002u
#define OG_CO_ABORT_NO_OBJECT 0x06020000u
#define OG_CO_ABORT_NOT_MAPPABLE 0x06040041u
#define OG_CO_ABORT_PDO_LENGTH 0x06040042u
#define OG_CO_ABORT_PARAM_INCOMPAT 0x06040043u
#define OG_CO_ABORT_HARDWARE 0x06060000u
#define OG_CO_ABORT_LENGTH 0x06070010u
#define OG_CO_ABORT_LENGTH_HIGH 0x06070012u
#define OG_CO_ABORT_LENGTH_LOW 0x06070013u
#define OG_CO_ABORT_NO_SUB 0x06090011u
#define OG_CO_ABORT_VALUE 0x06090030u
#define OG_CO_ABORT_VALUE_HIGH 0x06090031u
#define OG_CO_ABORT_VALUE_LOW 0x06090032u
#define OG_CO_ABORT_GENERAL 0x08000000u
#define OG_CO_ABORT_STORE 0x08000020u
#define OG_CO_ABORT_LOCAL 0x08000021u
#define OG_CO_ABORT_STATE 0x08000022u
#define OG_CO_ABORT_NO_DATA 0x08000024u

/* English text of an abort code ("object does not exist", ...), "unknown abort code" otherwise. */
const char *og_co_abort_name(uint32_t code);

/* Default SDO response timeout (per request, restarted by every response). */
#define OG_CO_SDO_TIMEOUT_US 100000u

enum og_co_sdo_status {
    OG_CO_SDO_IDLE = 0,
    OG_CO_SDO_BUSY,   /* a request is out, waiting for the response */
    OG_CO_SDO_DONE,   /* last transfer completed */
    OG_CO_SDO_FAILED, /* last transfer failed: err and abort_code say why */
};

/* The SDO client of one node (requests 0x600 + node, responses 0x580 + node). Fields are
 * read-only for callers. Block transfer is not implemented. */
typedef struct og_co_sdo {
    uint8_t node;
    uint32_t timeout_us;
    enum og_co_sdo_status status;
    uint8_t phase;      /* internal: which response is awaited */
    bool upload;        /* the transfer reads from the server */
    uint16_t index;
    uint8_t sub;
    const uint8_t *src; /* download data (must stay valid until the transfer ends) */
    uint8_t *dst;       /* upload buffer */
    uint32_t cap;       /* upload buffer capacity */
    uint32_t size;      /* download: bytes to send; upload: bytes indicated or received */
    uint32_t pos;       /* bytes transferred */
    bool size_known;    /* upload: the server indicated the size */
    uint8_t toggle;     /* next segment's toggle bit, 0 or 0x10 */
    uint32_t t_req_us;  /* when the last request was sent */
    int err;            /* OG_OK, or why the last transfer failed */
    uint32_t abort_code; /* abort code received or sent (0: none) */
} og_co_sdo;

/* Reset s to idle for node 1..127 with the response timeout timeout_us (0: the default). */
void og_co_sdo_init(og_co_sdo *s, uint8_t node, uint32_t timeout_us);

/* Start writing len bytes of data to index:sub (expedited when len <= 4, else segmented with the
 * size indicated); the initiate request goes to tx. data must stay valid until the transfer ends.
 * Returns OG_OK, OG_EINVAL (len 0), OG_CO_EBUSY (a transfer is running) or OG_CO_ETXFULL. */
int og_co_sdo_download(og_co_sdo *s, uint16_t index, uint8_t sub, const uint8_t *data,
                       uint32_t len, uint32_t now_us, og_co_tx *tx);

/* Start reading index:sub into buf (capacity cap bytes); on completion s->size is the length.
 * Returns OG_OK, OG_EINVAL (cap 0), OG_CO_EBUSY or OG_CO_ETXFULL. */
int og_co_sdo_upload(og_co_sdo *s, uint16_t index, uint8_t sub, uint8_t *buf, uint32_t cap,
                     uint32_t now_us, og_co_tx *tx);

/* Feed a frame; frames other than 8-byte responses 0x580 + node of a running transfer are
 * ignored. The next request (or an abort) goes to tx. Returns OG_OK (ignored, in progress or
 * completed: see s->status), or the failure: OG_CO_ESDO_ABORT (server abort, s->abort_code),
 * OG_CO_ESDO_PROTOCOL (wrong command specifier, index:sub or toggle: abort 0x05040001,
 * 0x05030000 or 0x06070010 sent), OG_CO_ESDO_OVERFLOW (abort 0x05040005 sent), OG_CO_ETXFULL. */
int og_co_sdo_rx(og_co_sdo *s, const og_co_frame *f, uint32_t now_us, og_co_tx *tx);

/* Check the timeout: when now - last request >= timeout_us, send abort 0x05040000 and fail.
 * Returns OG_OK (no timeout, or idle) or OG_CO_ESDO_TIMEOUT. */
int og_co_sdo_tick(og_co_sdo *s, uint32_t now_us, og_co_tx *tx);

/* Abort the running transfer with code (abort frame to tx) and fail it with OG_CO_ESDO_ABORT.
 * Returns OG_OK (also when idle: nothing sent) or OG_CO_ETXFULL. */
int og_co_sdo_abort(og_co_sdo *s, uint32_t code, og_co_tx *tx);

/* True while a transfer is running. */
bool og_co_sdo_busy(const og_co_sdo *s);

/* ---- configuration script -------------------------------------------------------------------- */

/* One expedited SDO write of a configuration script: value (two's complement for signed
 * objects), size 1, 2 or 4 bytes. */
typedef struct og_co_sdo_write {
    uint16_t index;
    uint8_t sub;
    uint8_t size;
    uint32_t value;
} og_co_sdo_write;

/* The CiA 301 sequence that configures PDO m on node: disable (COB-ID | 0x80000000), mapping
 * count 0, entries, count, transmission type, inhibit time (TPDO only), enable (COB-ID).
 * Appends to out[*n..cap-1] and advances *n. Returns OG_OK, OG_EINVAL (bad map or node) or
 * OG_CO_ENOSPACE (out too small; *n unchanged). */
int og_co_pdo_config_writes(const og_co_pdo_map *m, uint8_t node, og_co_sdo_write *out, size_t cap,
                            size_t *n);

enum og_co_script_status {
    OG_CO_SCRIPT_IDLE = 0,
    OG_CO_SCRIPT_RUNNING,
    OG_CO_SCRIPT_DONE,
    OG_CO_SCRIPT_FAILED, /* failed_index:failed_sub, err, abort_code say which write and why */
};

/* Runs writes w[0..n-1] one after the other on one SDO client. Fields are read-only. */
typedef struct og_co_script {
    const og_co_sdo_write *w;
    size_t n;
    size_t pos; /* the write in progress (== n when done) */
    enum og_co_script_status status;
    bool inflight;  /* write pos has been started on the SDO client */
    uint8_t buf[4]; /* the little-endian value of the write in progress */
    int err;
    uint16_t failed_index;
    uint8_t failed_sub;
    uint32_t abort_code;
} og_co_script;

/* Start the script on sdo (which must be idle): the first download goes to tx. w must stay
 * valid until the script ends. Returns OG_OK, OG_EINVAL (a size not 1, 2 or 4), OG_CO_EBUSY or
 * OG_CO_ETXFULL. An empty script is done at once. */
int og_co_script_start(og_co_script *r, og_co_sdo *sdo, const og_co_sdo_write *w, size_t n,
                       uint32_t now_us, og_co_tx *tx);

/* Advance after og_co_sdo_rx/og_co_sdo_tick: start the next write when the current one is done,
 * record the failing write otherwise. Returns OG_OK (running or done), or the SDO error of the
 * failed write (OG_CO_ESDO_*; the script is then FAILED), or OG_CO_ETXFULL. */
int og_co_script_step(og_co_script *r, og_co_sdo *sdo, uint32_t now_us, og_co_tx *tx);

/* Write a one-line report into buf (size bytes, always NUL-terminated when size > 0), e.g.
 * "failed at write 5/33 0x1600:01: abort 0x06020000 object does not exist". Returns the length
 * of the text (truncated to size - 1). */
size_t og_co_script_report(const og_co_script *r, char *buf, size_t size);

#ifdef __cplusplus
}
#endif

#endif
