/* co_internal.h - little helpers shared by the CANopen sources (co_codec.c, co_sdo.c,
 * co_master.c), one copy each as static inline: byte order, time, frame and node checks. Not part
 * of the API: include it from firmware/co_*.c only.
 */
#ifndef OG_CO_INTERNAL_H
#define OG_CO_INTERNAL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "co_codec.h"
#include "co_sdo.h"

/* True when the wrapping time now has reached due (less than half the range past it). */
static inline bool time_reached(uint32_t now_us, uint32_t due_us)
{
    return (uint32_t)(now_us - due_us) < 0x80000000u;
}

static inline void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)(v >> 8);
}

static inline void put_u32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++) {
        p[i] = (uint8_t)((v >> (8 * i)) & 0xFFu);
    }
}

static inline uint16_t get_u16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (p[1] << 8));
}

static inline uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static inline void frame_init(og_co_frame *f, uint32_t id, uint8_t len)
{
    memset(f, 0, sizeof(*f));
    f->id = id;
    f->len = len;
}

static inline bool node_ok(uint8_t node)
{
    return node >= 1 && node <= 127;
}

/* og_co_pdo_encode and og_co_pdo_decode for a mapping and a node already checked (a validated
 * og_co_cfg's, og_co_cfg_validate): the master's servo-period path, without checking the
 * mapping again for every node and frame. Return as those, less OG_EINVAL. */
int og_co_pdo_encode_checked(const og_co_pdo_map *m, uint8_t node, const int64_t *values,
                             og_co_frame *f);
int og_co_pdo_decode_checked(const og_co_pdo_map *m, uint8_t node, const og_co_frame *f,
                             int64_t *values);

/* Append one write to out[*n] if there is room. */
static inline bool add_write(og_co_sdo_write *out, size_t cap, size_t *n, uint16_t index,
                             uint8_t sub, uint8_t size, uint32_t value)
{
    if (*n >= cap) {
        return false;
    }
    out[*n] = (og_co_sdo_write){index, sub, size, value};
    (*n)++;
    return true;
}

#endif
