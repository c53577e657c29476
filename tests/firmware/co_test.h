/* co_test.h - helpers shared by the CANopen tests (test_co_*.c): frames from bytes, a frame
 * assert that prints both frames, the default configuration, an SDO write list assert. Include it
 * after og_test.h (cmocka) and firmware/canopen.h.
 */
#ifndef OG_CO_TEST_H
#define OG_CO_TEST_H

#include <stdbool.h>
#include <string.h>

#include "firmware/canopen.h"
#include "og_test.h"

/* A frame from its id, length and bytes. */
static inline og_co_frame mk(uint32_t id, uint8_t len, const uint8_t *d)
{
    og_co_frame f;
    memset(&f, 0, sizeof(f));
    f.id = id;
    f.len = len;
    memcpy(f.data, d, len);
    return f;
}
#define MK(id, len, ...) mk((id), (len), (const uint8_t[]){0, __VA_ARGS__} + 1)

/* Fail unless *f has exactly this id, length and data bytes. */
static inline void frame_is(const og_co_frame *f, uint32_t id, uint8_t len, const uint8_t *d,
                            int line)
{
    if (f->id != id || f->len != len || memcmp(f->data, d, len) != 0) {
        print_error("line %d: frame %03X [%u]", line, (unsigned)f->id, f->len);
        for (int i = 0; i < f->len; i++) {
            print_error(" %02X", f->data[i]);
        }
        print_error(", expected %03X [%u]", (unsigned)id, len);
        for (int i = 0; i < len; i++) {
            print_error(" %02X", d[i]);
        }
        print_error("\n");
        fail();
    }
}
#define FRAME_IS(f, id, len, ...) \
    frame_is((f), (id), (len), (const uint8_t[]){0, __VA_ARGS__} + 1, __LINE__)
#define FRAME_EMPTY(f, id) frame_is((f), (id), 0, (const uint8_t[]){0}, __LINE__)

static inline og_co_cfg defaults(void)
{
    og_co_cfg c;
    og_co_cfg_defaults(&c);
    return c;
}

static inline void expect_writes(const og_co_sdo_write *got, size_t n, const og_co_sdo_write *want,
                                 size_t n_want)
{
    assert_int_equal(n, n_want);
    for (size_t i = 0; i < n; i++) {
        if (got[i].index != want[i].index || got[i].sub != want[i].sub ||
            got[i].size != want[i].size || got[i].value != want[i].value) {
            print_error("write %zu: %04X:%02X [%u] = 0x%08X, expected %04X:%02X [%u] = 0x%08X\n",
                        i, got[i].index, got[i].sub, got[i].size, (unsigned)got[i].value,
                        want[i].index, want[i].sub, want[i].size, (unsigned)want[i].value);
            fail();
        }
    }
}

#endif
