/* canopen.h - the CiA 301 master logic of the controller: NMT, SYNC, PDO, SDO client, heartbeat
 * consumer and producer, EMCY consumer and the bus-load budget (DESIGN.md §5, docs/canopen.md).
 *
 * Pure protocol: frames in (og_co_rx), frames out (appended to an og_co_tx the caller drains onto
 * the bus), time passed in as uint32_t microseconds (wrapping after 71 minutes is handled: every
 * comparison is on the difference now - then). Nothing here allocates, reads a clock or touches a
 * socket. Layers, each usable alone:
 *   - frame codecs: og_co_nmt_encode, og_co_heartbeat_*, og_co_sync_encode, og_co_emcy_*;
 *   - PDOs from a mapping table (og_co_pdo_map: data, not code) with og_co_pdo_encode/decode and
 *     the SDO writes that configure the mapping on a drive;
 *   - one SDO client per node (og_co_sdo) and a runner of configuration scripts (og_co_script);
 *   - heartbeat (og_co_hb) and EMCY (og_co_emcy_rx) consumers;
 *   - og_co_master: all of the above for the configured drives, stepped by og_co_rx/og_co_tick;
 *   - og_co_budget_compute: worst-case bus load of the configured PDO set.
 */
#ifndef OG_CANOPEN_H
#define OG_CANOPEN_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "co_frame.h"
#include "og_error.h"
#include "og_real.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Error codes of this module (below -100, apart from og_error.h's OG_EINVAL for bad arguments). */
enum og_co_err {
    OG_CO_ELEN = -101,          /* frame length (DLC) wrong for its protocol or mapping */
    OG_CO_ECOBID = -102,        /* frame id (or RTR flag) not the one this decoder expects */
    OG_CO_EVALUE = -103,        /* value does not fit its field, or a byte is not a valid code */
    OG_CO_EBUSY = -104,         /* an SDO transfer is already running on this node */
    OG_CO_ESDO_ABORT = -105,    /* the SDO server aborted the transfer (abort code recorded) */
    OG_CO_ESDO_TIMEOUT = -106,  /* no SDO response within the timeout (abort 0x05040000 sent) */
    OG_CO_ESDO_PROTOCOL = -107, /* unexpected SDO response or toggle error (abort sent) */
    OG_CO_ESDO_OVERFLOW = -108, /* uploaded data larger than the buffer (abort sent) */
    OG_CO_EBUSLOAD = -109,      /* cyclic traffic above 100 % of the bit rate */
    OG_CO_ETXFULL = -110,       /* the output frame buffer is full: frame dropped */
    OG_CO_ENODE = -111,         /* node id not configured (or not 1..127) */
    OG_CO_ENOSPACE = -112,      /* output array too small */
};

/* Short English name of an og_co_err or og_err code; never NULL. */
const char *og_co_strerror(int err);

/* Capacities (static storage; the DESIGN set needs 3 nodes, 4 PDOs, 2 entries). */
#define OG_CO_MAX_NODES 4
#define OG_CO_MAX_PDOS 8
#define OG_CO_MAX_ENTRIES 8
#define OG_CO_TX_MAX 24
#define OG_CO_SCRIPT_MAX (5 + OG_CO_MAX_PDOS * (5 + OG_CO_MAX_ENTRIES))

/* ---- output buffer ------------------------------------------------------------------------- */

/* Frames produced by one call or one cycle, in order; the caller sends frame[0..n-1] and clears. */
typedef struct og_co_tx {
    uint8_t n;
    uint32_t dropped; /* frames refused because the buffer was full */
    og_co_frame frame[OG_CO_TX_MAX];
} og_co_tx;

/* Empty tx (n = 0); the dropped count is kept. */
void og_co_tx_clear(og_co_tx *tx);

/* Append a copy of *f to tx. Returns OG_OK, or OG_CO_ETXFULL (frame dropped, counted). */
int og_co_tx_push(og_co_tx *tx, const og_co_frame *f);

/* ---- NMT, heartbeat, SYNC, EMCY frames ----------------------------------------------------- */

/* NMT commands (CiA 301 §7.2.8.3.1), byte 0 of the frame on COB-ID 0x000. */
enum og_co_nmt_cmd {
    OG_CO_NMT_START = 0x01,
    OG_CO_NMT_STOP = 0x02,
    OG_CO_NMT_PREOP = 0x80,
    OG_CO_NMT_RESET_NODE = 0x81,
    OG_CO_NMT_RESET_COMM = 0x82,
};

/* NMT states in a heartbeat (0x700 + node, one byte). */
enum og_co_nmt_state {
    OG_CO_STATE_BOOTUP = 0x00,
    OG_CO_STATE_STOPPED = 0x04,
    OG_CO_STATE_OPERATIONAL = 0x05,
    OG_CO_STATE_PREOP = 0x7F,
    OG_CO_STATE_UNKNOWN = 0xFF, /* nothing received yet (never on the wire) */
};

#define OG_CO_COB_NMT 0x000u
#define OG_CO_COB_SYNC 0x080u
#define OG_CO_COB_EMCY 0x080u /* + node */
#define OG_CO_COB_SDO_TX 0x580u /* + node: server -> client (responses) */
#define OG_CO_COB_SDO_RX 0x600u /* + node: client -> server (requests) */
#define OG_CO_COB_HEARTBEAT 0x700u /* + node */

/* Encode an NMT command for node (1..127, or 0 = all nodes) into *f: id 0x000, 2 bytes [cmd, node].
 * Returns OG_OK, or OG_EINVAL (cmd not an og_co_nmt_cmd, node > 127). */
int og_co_nmt_encode(uint8_t cmd, uint8_t node, og_co_frame *f);

/* Encode a heartbeat (state OG_CO_STATE_*, 0x00 = boot-up) of node 1..127 into *f.
 * Returns OG_OK, or OG_EINVAL (node out of 1..127, state not a valid NMT state). */
int og_co_heartbeat_encode(uint8_t node, uint8_t state, og_co_frame *f);

/* Parse a boot-up/heartbeat frame (0x701..0x77F, one byte). Returns OG_OK with *node and *state
 * set, OG_CO_ECOBID (other id or RTR), OG_CO_ELEN (len != 1) or OG_CO_EVALUE (state byte not
 * 0x00/0x04/0x05/0x7F). */
int og_co_heartbeat_decode(const og_co_frame *f, uint8_t *node, uint8_t *state);

/* Encode SYNC (0x080) into *f: no data when counter is 0, else one byte counter (1..240).
 * Returns OG_OK, or OG_EINVAL (counter > 240). */
int og_co_sync_encode(uint8_t counter, og_co_frame *f);

/* An emergency message: error code (0x0000 = error reset / no error), error register 0x1001,
 * five manufacturer-specific bytes. */
typedef struct og_co_emcy {
    uint16_t code;
    uint8_t reg;
    uint8_t mfr[5];
} og_co_emcy;

/* Encode the EMCY of node 1..127 into *f (0x080 + node, 8 bytes, code little-endian).
 * Returns OG_OK, or OG_EINVAL (node out of range). */
int og_co_emcy_encode(uint8_t node, const og_co_emcy *e, og_co_frame *f);

/* Parse an EMCY frame (0x081..0x0FF, 8 bytes). Returns OG_OK, OG_CO_ECOBID (other id, RTR) or
 * OG_CO_ELEN (len != 8). */
int og_co_emcy_decode(const og_co_frame *f, uint8_t *node, og_co_emcy *e);

/* ---- PDO mapping ----------------------------------------------------------------------------- */

/* One mapped object: index, subindex, length in bits (1..32), signed or unsigned integer. */
typedef struct og_co_map_entry {
    uint16_t index;
    uint8_t sub;
    uint8_t bits;
    bool is_signed;
} og_co_map_entry;

/* Direction seen from the drive, as CiA 301 names it. */
enum og_co_pdo_dir {
    OG_CO_RPDO = 0, /* received by the drive: master -> drive (0x1400/0x1600 + num - 1) */
    OG_CO_TPDO = 1, /* transmitted by the drive: drive -> master (0x1800/0x1A00 + num - 1) */
};

/* Transmission types (0x14xx/0x18xx sub 2). */
#define OG_CO_TT_SYNC 1u          /* every SYNC (0: on SYNC when changed, n <= 240: n-th SYNC) */
#define OG_CO_TT_EVENT_MFR 254u   /* event-driven, manufacturer-specific */
#define OG_CO_TT_EVENT 255u       /* event-driven, device-profile (CiA 402: on change) */

/* A PDO: its number, COB-ID (cob_base + node id), transmission type, inhibit time and mapping.
 * inhibit_100us: TPDO minimum interval written to 0x18xx sub 3 (100 us units); for an
 * event-driven RPDO it is the master's own minimum interval between sends (0: at most once per
 * og_co_send_rpdos call, i.e. once per cycle). */
typedef struct og_co_pdo_map {
    const char *name;
    enum og_co_pdo_dir dir;
    uint8_t num; /* 1..4 for the pre-defined connection set (1..512 allowed) */
    uint16_t cob_base;
    uint8_t trans_type;
    uint16_t inhibit_100us;
    uint8_t n_entries;
    og_co_map_entry entry[OG_CO_MAX_ENTRIES];
} og_co_pdo_map;

/* The mapping of DESIGN.md §5 (the same for nodes 1..3). */
extern const og_co_pdo_map og_co_rpdo1_torque;      /* 0x200+n: 0x6071 INT16, every SYNC */
extern const og_co_pdo_map og_co_rpdo2_controlword; /* 0x300+n: 0x6040 UINT16, on change */
extern const og_co_pdo_map og_co_tpdo1_pos_vel;     /* 0x180+n: 0x6064 INT32 + 0x606C INT32, SYNC */
extern const og_co_pdo_map og_co_tpdo2_status;      /* 0x280+n: 0x6041 UINT16 + 0x6061 INT8,
                                                       on change, inhibit 10 ms */

/* Check a mapping: 1..8 entries of 1..32 bits, 64 bits at most, num 1..512, COB-ID base valid
 * for node ids up to 127. Returns OG_OK or OG_EINVAL. */
int og_co_pdo_check(const og_co_pdo_map *m);

/* Data length in bytes of the PDO (ceil of the mapped bits / 8). */
uint8_t og_co_pdo_len(const og_co_pdo_map *m);

/* True when the PDO is synchronous (transmission type 0..240: sent on SYNC; type 0 only when
 * changed, types n > 1 every n-th SYNC; the budget counts every one of them in every period). */
bool og_co_pdo_is_sync(const og_co_pdo_map *m);

/* Communication parameter index of the PDO: 0x1400 (RPDO) or 0x1800 (TPDO) + num - 1. */
uint16_t og_co_pdo_comm_index(const og_co_pdo_map *m);

/* Mapping parameter index of the PDO: 0x1600 (RPDO) or 0x1A00 (TPDO) + num - 1. */
uint16_t og_co_pdo_map_index(const og_co_pdo_map *m);

/* Mapping entry as written to 0x16xx/0x1Axx: index << 16 | sub << 8 | bits. */
uint32_t og_co_map_entry_value(const og_co_map_entry *e);

/* Pack values[0..n_entries-1] (one per entry, in its integer range) little-endian, bit after bit,
 * into *f for node 1..127. Returns OG_OK, OG_EINVAL (bad map or node) or OG_CO_EVALUE (a value
 * outside its entry's range; *f untouched). */
int og_co_pdo_encode(const og_co_pdo_map *m, uint8_t node, const int64_t *values, og_co_frame *f);

/* Unpack *f (sign-extending signed entries) into values[0..n_entries-1]. Returns OG_OK,
 * OG_EINVAL (bad map or node), OG_CO_ECOBID (id != cob_base + node, or RTR) or OG_CO_ELEN (len
 * != og_co_pdo_len: the master is strict, a drive answering another mapping is a fault). */
int og_co_pdo_decode(const og_co_pdo_map *m, uint8_t node, const og_co_frame *f, int64_t *values);

/* RPDO1 of node (1..127): target torque 0x6071 in permille of rated. Returns OG_OK or
 * OG_EINVAL (node). */
int og_co_encode_target_torque(uint8_t node, int16_t torque_permille, og_co_frame *f);

/* RPDO2 of node (1..127): controlword 0x6040. Returns OG_OK or OG_EINVAL (node). */
int og_co_encode_controlword(uint8_t node, uint16_t controlword, og_co_frame *f);

/* TPDO1 of node: position actual 0x6064 (increments) and velocity actual 0x606C (increments/s).
 * Returns OG_OK (outputs set), OG_EINVAL, OG_CO_ECOBID or OG_CO_ELEN (outputs untouched). */
int og_co_decode_position_velocity(uint8_t node, const og_co_frame *f, int32_t *position_inc,
                                   int32_t *velocity_inc_s);

/* TPDO2 of node: statusword 0x6041 and modes of operation display 0x6061. Returns OG_OK (outputs
 * set), OG_EINVAL, OG_CO_ECOBID or OG_CO_ELEN (outputs untouched). */
int og_co_decode_status(uint8_t node, const og_co_frame *f, uint16_t *statusword,
                        int8_t *mode_display);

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

/* ---- heartbeat and EMCY consumers ------------------------------------------------------------ */

/* Heartbeat consumer of one node. Monitoring starts at the first boot-up or heartbeat received
 * (CiA 301); "lost" latches until og_co_hb_clear. */
typedef struct og_co_hb {
    bool armed;        /* a heartbeat or boot-up was received: the timer runs */
    bool lost;         /* latched: no heartbeat within the consumer time */
    bool bootup_seen;  /* latched: a boot-up message was received */
    uint8_t state;     /* last NMT state received (OG_CO_STATE_UNKNOWN before any) */
    uint32_t last_us;  /* time of the last reception */
    uint32_t count;    /* heartbeats and boot-ups received */
    uint32_t bootups;  /* boot-ups received */
} og_co_hb;

/* Reset h: not armed, nothing latched, state unknown. */
void og_co_hb_init(og_co_hb *h);

/* Record a heartbeat or boot-up (state 0x00) received at now_us; restarts the timer. */
void og_co_hb_rx(og_co_hb *h, uint8_t state, uint32_t now_us);

/* Check the consumer time (ms; 0 disables): latch lost when now - last >= consumer time.
 * Returns h->lost. */
bool og_co_hb_check(og_co_hb *h, uint16_t consumer_ms, uint32_t now_us);

/* Clear the latches (lost, bootup_seen); the timer keeps running from the last reception, so a
 * node that is still silent latches lost again at the next check. */
void og_co_hb_clear(og_co_hb *h);

/* EMCY consumer of one node: an error code != 0 latches fault; an EMCY with code 0x0000 (error
 * reset) releases it. last and the count keep the history. */
typedef struct og_co_emcy_rx {
    bool fault;
    og_co_emcy last;  /* last EMCY received */
    og_co_emcy fault_emcy; /* the EMCY that set the latch */
    uint32_t count;
} og_co_emcy_rx;

/* Reset e: no fault, nothing received. */
void og_co_emcy_rx_init(og_co_emcy_rx *e);

/* Record an EMCY. */
void og_co_emcy_rx_feed(og_co_emcy_rx *e, const og_co_emcy *msg);

/* ---- the master ------------------------------------------------------------------------------ */

/* Bus and drive configuration (constant while running). og_co_cfg_defaults gives DESIGN §5. */
typedef struct og_co_cfg {
    uint8_t n_nodes;
    uint8_t node_id[OG_CO_MAX_NODES]; /* 1, 2, 3 = x, y, z */
    uint8_t master_id;                /* the master's own node id: heartbeat 0x700 + id (0x7F) */
    uint32_t bit_rate;                /* bit/s (1000000) */
    uint32_t sync_period_us;          /* SYNC period = the master's 0x1006 (1000) */
    uint8_t sync_counter_max;         /* 0: SYNC without counter (len 0); 2..240: 0x1019 */
    uint16_t master_hb_ms;            /* heartbeat produced by the master (100; 0 = none) */
    uint16_t drive_hb_ms;             /* drives' producer heartbeat 0x1017 (100) */
    uint16_t hb_consumer_ms;          /* master's consumer time for each drive (300; 0 = off) */
    uint16_t drive_hb_consumer_ms;    /* drives' consumer time of the master, 0x1016 (300) */
    uint32_t sdo_timeout_us;          /* per SDO request (100000) */
    uint16_t tpdo_miss_max;           /* consecutive SYNCs without every sync TPDO that latch
                                         "missing" (3; 0 = off) */
    int16_t abort_option;             /* 0x6007 abort connection option code (3 = quick stop) */
    int8_t op_mode;                   /* 0x6060 modes of operation (10 = cyclic sync torque) */
    uint16_t max_torque_permille;     /* 0x6072 max torque, permille of rated (3000) */
    uint8_t n_pdos;
    const og_co_pdo_map *pdo[OG_CO_MAX_PDOS]; /* the same set on every node */
} og_co_cfg;

/* Fill c with DESIGN §5: nodes 1..3, master 0x7F, 1 Mbit/s, 1 ms SYNC, heartbeats 100/300 ms,
 * SDO timeout 100 ms, 0x6007 = 3, mode 10, max torque 3000 permille, the four PDOs above. */
void og_co_cfg_defaults(og_co_cfg *c);

/* Check c: node ids 1..127, distinct, master id distinct; bit rate and period > 0; counter 0 or
 * 2..240; consumer times longer than the producer times they watch; valid distinct PDOs whose
 * RPDO objects the master produces (0x6071, 0x6040). Returns OG_OK or OG_EINVAL. */
int og_co_cfg_validate(const og_co_cfg *c);

/* Index 0..n_nodes-1 of node id in c, or OG_CO_ENODE. */
int og_co_node_index(const og_co_cfg *c, uint8_t node);

/* Everything the master knows about one drive. Read-only for callers. */
typedef struct og_co_node {
    og_co_hb hb;
    og_co_emcy_rx emcy;
    og_co_sdo sdo;
    og_co_script script;
    og_co_sdo_write script_w[OG_CO_SCRIPT_MAX];
    /* objects received in TPDOs (0x6064, 0x606C, 0x6041, 0x6061, 0x6077) */
    int32_t position_inc;
    int32_t velocity_inc_s;
    uint16_t statusword;
    int8_t mode_display;
    int16_t torque_actual_permille;
    bool status_seen;               /* a statusword was received */
    uint32_t tpdo_count[OG_CO_MAX_PDOS]; /* per cfg->pdo slot */
    uint8_t sync_rx_mask;           /* sync TPDO slots received since the last SYNC */
    bool tpdo_armed;                /* a sync TPDO was received since NMT start: monitoring on */
    uint16_t tpdo_missed;           /* consecutive SYNC periods missing a sync TPDO */
    bool tpdo_missing;              /* latched: tpdo_missed reached cfg->tpdo_miss_max */
    uint32_t rx_bad;                /* malformed frames from this node */
    uint8_t nmt_cmd;                /* last NMT command sent to it (0: none) */
    bool configured;                /* its configuration script completed */
    bool rebooted;                  /* latched: boot-up received after it was configured */
    /* RPDOs last sent, for on-change transmission */
    uint8_t rpdo_last[OG_CO_MAX_PDOS][8];
    bool rpdo_sent[OG_CO_MAX_PDOS];
    uint32_t rpdo_t_us[OG_CO_MAX_PDOS];
} og_co_node;

typedef struct og_co_master {
    og_co_node node[OG_CO_MAX_NODES];
    uint32_t t_sync_us;     /* when the next SYNC is due */
    uint32_t t_hb_us;       /* when the master's next heartbeat is due */
    uint8_t sync_counter;   /* last counter sent (with sync_counter_max) */
    uint32_t sync_count;    /* SYNCs sent */
    uint32_t sync_skipped;  /* SYNC periods skipped because a tick came a period late or more */
    uint32_t rx_ignored;    /* frames for nobody here (other nodes, RTR, unknown ids) */
    uint32_t rx_error_frames;
} og_co_master;

/* Reset m for the validated cfg: nothing received, SDO clients idle, first SYNC and heartbeat due
 * at now_us. */
void og_co_master_init(const og_co_cfg *cfg, og_co_master *m, uint32_t now_us);

/* Dispatch one received frame: boot-up/heartbeat, EMCY, TPDO (stored in the node), SDO response
 * (and the node's configuration script). Frames of other nodes, RTR and unknown ids are counted
 * and ignored. Returns OG_OK, OG_CO_ELEN/OG_CO_EVALUE (malformed frame of a configured node:
 * counted in rx_bad, treat as a fault of that node), the SDO or script error of that node
 * (OG_CO_ESDO_*), or OG_CO_ETXFULL. */
int og_co_rx(const og_co_cfg *cfg, og_co_master *m, const og_co_frame *f, uint32_t now_us,
             og_co_tx *tx);

/* Time step, call at least once per SYNC period with now >= the due time: SYNC when due (on the
 * grid init + k * period; a tick a period late or more sends one SYNC and counts the skipped
 * ones) with the TPDO-missing check, the master's heartbeat when due, the heartbeat consumers, SDO
 * timeouts and scripts. Returns OG_OK, the first SDO/script error (OG_CO_ESDO_TIMEOUT...) or
 * OG_CO_ETXFULL. */
int og_co_tick(const og_co_cfg *cfg, og_co_master *m, uint32_t now_us, og_co_tx *tx);

/* Send the RPDOs of every node: synchronous ones always, event-driven ones when their data
 * changed (or were never sent) and their inhibit time has passed. torque_permille[i] and
 * controlword[i] are node i's 0x6071 and 0x6040. Returns OG_OK, OG_CO_EVALUE or OG_CO_ETXFULL. */
int og_co_send_rpdos(const og_co_cfg *cfg, og_co_master *m, uint32_t now_us,
                     const int16_t *torque_permille, const uint16_t *controlword, og_co_tx *tx);

/* Send NMT command cmd to node (a configured id, or 0 = all) and update the master's view:
 * start re-arms TPDO monitoring at the first TPDO; stop, pre-op and resets disarm it; resets
 * also disarm the heartbeat consumer until the boot-up. Returns OG_OK, OG_EINVAL (bad cmd),
 * OG_CO_ENODE or OG_CO_ETXFULL. */
int og_co_nmt(const og_co_cfg *cfg, og_co_master *m, uint8_t cmd, uint8_t node, og_co_tx *tx);

/* Build the drive configuration script for node id node (DESIGN §5, docs/canopen.md):
 * 0x1017 producer heartbeat, 0x1016:01 consumer of the master, every PDO of cfg, 0x6007,
 * 0x6060, 0x6072, 0x1006 (the SYNC period). Appends to out[*n..cap-1]. Returns OG_OK, OG_EINVAL or OG_CO_ENOSPACE. */
int og_co_drive_script(const og_co_cfg *cfg, uint8_t node, og_co_sdo_write *out, size_t cap,
                       size_t *n);

/* Build the script of node index idx into m and start it on its SDO client; og_co_rx/og_co_tick
 * step it; see m->node[idx].script for the result. Returns OG_OK, OG_EINVAL (idx),
 * OG_CO_EBUSY or OG_CO_ETXFULL. */
int og_co_configure(const og_co_cfg *cfg, og_co_master *m, int idx, uint32_t now_us,
                    og_co_tx *tx);

/* True when node idx has a latched communication fault: heartbeat lost, boot-up after its
 * configuration (the drive reset and lost it), EMCY fault, sync TPDO missing. */
bool og_co_node_faulted(const og_co_master *m, int idx);

/* Clear node idx's latches (heartbeat lost, boot-up seen, rebooted, TPDO missing); the EMCY
 * latch follows the drive (released by its EMCY 0x0000). A rebooted node must be configured
 * again. */
void og_co_node_clear(og_co_master *m, int idx);

/* ---- bus-load budget ------------------------------------------------------------------------- */

/* Worst-case length in bits of a CAN 2.0A data frame with n (0..8) data bytes including the
 * worst-case stuff bits and the 3-bit interframe space: 44 + 8n + floor((34 + 8n - 1) / 4) + 3,
 * which equals 55 + 10n for every n in 0..8 (DESIGN §5's rule is exact). */
uint32_t og_co_frame_bits(uint8_t n);

/* The same frame without stuff bits: 47 + 8n. */
uint32_t og_co_frame_bits_nostuff(uint8_t n);

/* Bus load of a configuration. Loads are fractions of the bit rate (0.685 = 68.5 %). */
typedef struct og_co_budget {
    uint32_t cyclic_bits;         /* per SYNC period: SYNC + every synchronous PDO of every node */
    uint32_t cyclic_bits_nostuff;
    og_real cyclic_load;          /* cyclic_bits / (period * bit rate): the verdict's figure */
    og_real cyclic_load_nostuff;
    uint32_t worst_cycle_bits;    /* cyclic_bits + one blocking 8-byte frame (135) */
    uint32_t event_bits_s;        /* event-driven PDOs, each at its worst rate */
    og_real event_load;
    uint32_t heartbeat_bits_s;    /* drives' and master's heartbeats */
    og_real heartbeat_load;
    og_real total_load;           /* cyclic + event + heartbeat, bits per second / bit rate */
    bool warn;                    /* cyclic_load above 80 % */
} og_co_budget;

/* Compute the budget of cfg (valid PDO maps, bit rate and period > 0). Worst rate of an
 * event-driven PDO: one per max(inhibit time, SYNC period). Returns OG_OK (b->warn set above
 * 80 %), OG_CO_EBUSLOAD (cyclic load above 100 %: refuse the configuration; b filled) or
 * OG_EINVAL. */
int og_co_budget_compute(const og_co_cfg *cfg, og_co_budget *b);

#ifdef __cplusplus
}
#endif

#endif
