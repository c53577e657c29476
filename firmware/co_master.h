/* co_master.h - the master's side of the drives (part of canopen.h): heartbeat and EMCY
 * consumers, the bus configuration, og_co_master stepped by og_co_rx/og_co_tick, RPDOs, NMT and
 * the drives' configuration scripts.
 *
 * Time is passed in as uint32_t microseconds (wrapping handled: comparisons on the difference
 * now - then); frames out go to an og_co_tx the caller drains onto the bus.
 */
#ifndef OG_CO_MASTER_H
#define OG_CO_MASTER_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "co_codec.h"
#include "co_sdo.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Capacities of the master (static storage; the DESIGN set needs 3 nodes, 4 PDOs). */
#define OG_CO_MAX_NODES 4
#define OG_CO_MAX_PDOS 8
#define OG_CO_SCRIPT_MAX (5 + OG_CO_MAX_PDOS * (5 + OG_CO_MAX_ENTRIES))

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
    /* RPDOs last sent, for on-change transmission: the data, and the values they were packed
     * from (an unchanged value is not packed again to be compared) */
    uint8_t rpdo_last[OG_CO_MAX_PDOS][8];
    int16_t rpdo_last_torque[OG_CO_MAX_PDOS];
    uint16_t rpdo_last_controlword[OG_CO_MAX_PDOS];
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
 * 0x6060, 0x6072, 0x1006 (the SYNC period). Appends to out[*n..cap-1]. Returns OG_OK, OG_EINVAL
 * or OG_CO_ENOSPACE. */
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

#ifdef __cplusplus
}
#endif

#endif
