/* og_text.c - bounded text buffer without printf. */
#include "og_text.h"

void og_sb_init(og_sbuf *b, char *p, size_t n)
{
    b->p = p;
    b->n = n;
    b->len = 0;
    if (n > 0) {
        p[0] = '\0';
    }
}

void og_sb_putc(og_sbuf *b, char c)
{
    if (b->len + 1 < b->n) {
        b->p[b->len] = c;
        b->p[b->len + 1] = '\0';
    }
    b->len++;
}

void og_sb_puts(og_sbuf *b, const char *s)
{
    while (*s != '\0') {
        og_sb_putc(b, *s++);
    }
}

void og_sb_putn(og_sbuf *b, const char *s, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        og_sb_putc(b, s[i]);
    }
}

void og_sb_putu(og_sbuf *b, uint64_t v)
{
    char d[24];
    int k = 0;
    do {
        d[k++] = (char)('0' + (int)(v % 10));
        v /= 10;
    } while (v > 0 && k < (int)sizeof d);
    while (k > 0) {
        og_sb_putc(b, d[--k]);
    }
}

void og_sb_puthex(og_sbuf *b, uint32_t v, int digits)
{
    og_sb_puts(b, "0x");
    int n = 1;
    while (n < 8 && (v >> (4 * n)) != 0) {
        n++;
    }
    n = n < digits ? (digits < 8 ? digits : 8) : n;
    for (int k = n - 1; k >= 0; k--) {
        og_sb_putc(b, "0123456789ABCDEF"[(v >> (4 * k)) & 0xFu]);
    }
}

void og_sb_puti(og_sbuf *b, int64_t v)
{
    if (v < 0) {
        og_sb_putc(b, '-');
        og_sb_putu(b, (uint64_t)(-(v + 1)) + 1u);
    } else {
        og_sb_putu(b, (uint64_t)v);
    }
}

void og_sb_putr(og_sbuf *b, og_real x)
{
    if (x != x) {
        og_sb_puts(b, "nan");
        return;
    }
    if (x < 0) {
        og_sb_putc(b, '-');
        x = -x;
    }
    if (!(x < OG_R(1e15))) {
        og_sb_puts(b, x > OG_R(1e15) && !isfinite(x) ? "inf" : ">1e15");
        return;
    }
    /* Decimals for about 5 significant digits, then the fraction without trailing zeros. */
    int dec = x >= 1000 ? 1 : x >= 100 ? 2 : x >= 10 ? 3 : x >= 1 ? 4 : x >= OG_R(0.001) ? 5 : 8;
    uint64_t scale = 1;
    for (int k = 0; k < dec; k++) {
        scale *= 10;
    }
    og_real xs = x * (og_real)scale + OG_R(0.5);
    /* xs < 1e16: to an integer through two 32-bit halves (a 64-bit conversion of a float links a
     * soft-double helper on a Cortex-M4F). */
    const og_real two32 = OG_R(4294967296.0);
    const uint32_t hi = (uint32_t)(xs / two32);
    const og_real rest = xs - (og_real)hi * two32;
    const uint32_t lo = rest > 0 ? (rest < two32 ? (uint32_t)rest : UINT32_MAX) : 0u;
    uint64_t v = ((uint64_t)hi << 32) | lo;
    uint64_t ip = v / scale, fp = v % scale;
    og_sb_putu(b, ip);
    if (fp != 0) {
        char d[24];
        int k;
        for (k = dec - 1; k >= 0; k--) {
            d[k] = (char)('0' + (int)(fp % 10));
            fp /= 10;
        }
        k = dec;
        while (k > 0 && d[k - 1] == '0') {
            k--;
        }
        og_sb_putc(b, '.');
        for (int i = 0; i < k; i++) {
            og_sb_putc(b, d[i]);
        }
    }
}
