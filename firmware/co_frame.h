/* co_frame.h - one classic CAN 2.0A frame as a plain buffer, shared by the CANopen master
 * (firmware/canopen.c), the SocketCAN HAL and the C++ drive simulator.
 *
 * Only 11-bit identifiers are used (CiA 301 pre-defined connection set). The HAL copies between
 * this struct and struct can_frame; the protocol core never sees a socket, so it is testable with
 * hand-written frames.
 */
#ifndef OG_CO_FRAME_H
#define OG_CO_FRAME_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Bits of og_co_frame.flags. */
#define OG_CO_FLAG_RTR 0x01u /* remote transmission request: no data, len is the requested DLC */
#define OG_CO_FLAG_ERR 0x02u /* error frame reported by the controller (id/data: HAL-specific) */

/* Largest 11-bit identifier. */
#define OG_CO_ID_MAX 0x7FFu

/* A CAN frame: 11-bit id, 0..8 data bytes (data[len..7] are unspecified), flags OG_CO_FLAG_*. */
typedef struct og_co_frame {
    uint32_t id;
    uint8_t len;
    uint8_t data[8];
    uint8_t flags;
} og_co_frame;

#ifdef __cplusplus
}
#endif

#endif
