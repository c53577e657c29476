/* fake_drives.h - three scripted CiA 402 drives and a rigid-body machine behind them, on a plain
 * frame queue: the fake bus of the controller's unit tests (no OS, no vcan).
 *
 * Each drive answers as og-plant does, in a few lines: boot-up after NMT reset, heartbeats at its
 * 0x1017 period, an expedited SDO server keeping the objects the master writes (0x1006, 0x1017,
 * 0x6060 ...), NMT start/stop/pre-operational, the CiA 402 state machine driven by RPDO2's
 * controlword, TPDO2 (statusword, mode display) on change, and on every SYNC in Operational:
 * the machine advanced one SYNC period with the torque that was active, TPDO1 (position,
 * velocity) latched, the torque of the last RPDO1 made active. The machine is the core's own
 * direct dynamic model (og_dyn_direct), integrated in 4 substeps; it moves only while every drive
 * is in Operation enabled, and is held (brakes) otherwise.
 * Faults are injected by setting the fields marked "inject".
 */
#ifndef FAKE_DRIVES_H
#define FAKE_DRIVES_H

#include <stdbool.h>
#include <stdint.h>

#include "firmware/canopen.h"
#include "firmware/machine.h"

#define FAKE_QUEUE 64

typedef struct fake_drive {
    uint8_t node;
    uint8_t nmt;            /* 0 not booted, 0x7F pre-operational, 0x05 operational, 0x04 stopped */
    uint8_t ds;             /* CiA 402 state: enum og_cia402_state */
    uint16_t controlword;   /* last received */
    uint16_t statusword_sent;
    bool status_sent;
    int8_t mode;            /* 0x6060 written by the master */
    uint16_t hb_ms;         /* 0x1017 */
    uint32_t period_us;     /* 0x1006 */
    uint32_t t_hb_us;       /* next heartbeat due */
    int16_t torque_rx;      /* last RPDO1 */
    int16_t torque_active;  /* applied since the last SYNC */
    uint32_t sdo_writes;    /* expedited downloads answered */
    /* inject */
    bool off;               /* answers nothing at all (no power) */
    bool no_heartbeat;      /* stops producing heartbeats */
    bool no_tpdo1;          /* stops sending TPDO1 */
    bool stuck;             /* its axis stops moving (the others go on) */
    int32_t dither_inc;     /* reported position alternates +-dither_inc around the true one */
    uint16_t sdo_abort_index; /* an SDO download of this object is aborted (0: none) */
    bool start_in_fault;    /* boots in Fault (left there by an earlier session) */
    bool fault_sticky;      /* a fault that the fault-reset edge does not clear */
    int32_t jump_inc_once;  /* added to the position of the next TPDO1 only (a forged jump) */
} fake_drive;

typedef struct fake_bus {
    const og_machine *m;
    fake_drive d[3];
    double q_m[3], qd_m_s[3];  /* the machine's joints (double in every build) */
    uint32_t now_us;
    uint32_t syncs;
    uint32_t preop_cmds;       /* NMT pre-operational commands seen */
    bool sync_lost;            /* inject: SYNCs no longer reach the drives */
    og_co_frame q[FAKE_QUEUE]; /* frames from the drives, waiting for the master */
    int head, n;
    uint32_t dropped;
} fake_bus;

/* Drives 1, 2, 3 unpowered-on (waiting for NMT reset), the machine at rest at joints q0_m. */
void fake_bus_init(fake_bus *b, const og_machine *m, const og_real q0_m[3]);

/* A frame from the master at b->now_us: the drives react (answers queue up). */
void fake_bus_send(fake_bus *b, const og_co_frame *f);

/* The next frame for the master: 1 with *f, 0 when none is queued. */
int fake_bus_recv(fake_bus *b, og_co_frame *f);

/* Time passes to now_us: heartbeats that fell due are queued. */
void fake_bus_advance(fake_bus *b, uint32_t now_us);

/* Drive i sends an EMCY with code (0x2310 ...) and enters Fault reaction active, then Fault. */
void fake_bus_fault(fake_bus *b, int i, uint16_t code);

/* Drive i changes state by itself (ds: enum og_cia402_state), e.g. to Switch on disabled as a
 * drive whose enable input dropped; TPDO2 tells the master. */
void fake_bus_set_state(fake_bus *b, int i, int ds);

#endif
