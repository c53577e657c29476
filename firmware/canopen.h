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
 *
 * This header is the whole; each layer has its own: co_codec.h (error codes, output buffer, frame
 * and PDO codecs), co_sdo.h (SDO client, configuration scripts, PDO configuration writes),
 * co_master.h (consumers, the master), co_budget.h (the budget).
 */
#ifndef OG_CANOPEN_H
#define OG_CANOPEN_H

#include "co_codec.h"
#include "co_sdo.h"
#include "co_master.h"
#include "co_budget.h"

#endif
