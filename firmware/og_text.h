/* og_text.h - a bounded text buffer for messages of the core, without printf: the core stays
 * freestanding (no stdio), yet errors can say what and where. Output is always NUL-terminated
 * and truncated to the capacity; len counts the full text so a caller can tell it was cut. */
#ifndef OG_TEXT_H
#define OG_TEXT_H

#include <stddef.h>
#include <stdint.h>

#include "og_real.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct og_sbuf {
    char *p;
    size_t n;   /* capacity, NUL included */
    size_t len; /* length of the full text (may exceed n - 1) */
} og_sbuf;

/* Start an empty text in p (n bytes; n = 0 writes nothing). */
void og_sb_init(og_sbuf *b, char *p, size_t n);

/* Append one character / a NUL-terminated string / n characters. */
void og_sb_putc(og_sbuf *b, char c);
void og_sb_puts(og_sbuf *b, const char *s);
void og_sb_putn(og_sbuf *b, const char *s, size_t n);

/* Append an unsigned / signed decimal integer. */
void og_sb_putu(og_sbuf *b, uint64_t v);
void og_sb_puti(og_sbuf *b, int64_t v);

/* Append v in hexadecimal, "0x" then at least digits upper-case digits ("0x2310", "0x06090030"). */
void og_sb_puthex(og_sbuf *b, uint32_t v, int digits);

/* Append x with about 5 significant digits, trailing zeros removed ("0.18267", "812.3", "1.2");
 * "nan", "inf", ">1e15" beyond. */
void og_sb_putr(og_sbuf *b, og_real x);

#ifdef __cplusplus
}
#endif

#endif
