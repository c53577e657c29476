/* co_codec.h - the CiA 301 frame codecs of the master (part of canopen.h): the module's error
 * codes, the output buffer, NMT, heartbeat, SYNC and EMCY frames, PDOs from mapping tables.
 *
 * Stateless but for the output buffer: values in, bytes out and back, no time. The frame itself
 * is og_co_frame (co_frame.h, shared with the HAL and og-plant).
 */
#ifndef OG_CO_CODEC_H
#define OG_CO_CODEC_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "co_frame.h"
#include "og_error.h"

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

/* Capacities of the codecs (static storage; the DESIGN set needs 2 entries; the master's
 * capacities are in co_master.h). */
#define OG_CO_MAX_ENTRIES 8
#define OG_CO_TX_MAX 24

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

#ifdef __cplusplus
}
#endif

#endif
