/*
 * hbma_proto.h - line framing, checksums and fixed-point fields of the softact rig protocol.
 *
 * Plain C99, header only, no heap, no printf: the same file builds into the Portenta sketch
 * (hbma_rig.ino) and into the host test harness (firmware/test/harness.c), which the Python
 * test suite compiles with gcc and feeds the transcripts also fed to the Python implementation
 * (softact.rig.protocol, softact.rig.firmware_sim.Firmware). The specification is
 * docs/PROTOCOL.md.
 *
 * A line is  '$' BODY '*' HH '\n'  where HH is the XOR of the BODY bytes as two upper-case hex
 * digits. Pressures are integers of 0.1 mbar ("e4") written as bar with four decimals.
 */
#ifndef HBMA_PROTO_H
#define HBMA_PROTO_H

#include <stddef.h>
#include <stdint.h>

#define HB_PROTO_VERSION 1
#define HB_MAX_LINE 120 /* bytes from '$' to '\n' inclusive */
#define HB_MAX_FIELDS 12

/* Reasons a line is rejected (hb_unframe). */
enum {
    HB_OK = 0,
    HB_E_NODOLLAR = 1,
    HB_E_TOOLONG = 2,
    HB_E_NOSUM = 3,
    HB_E_CHAR = 4,
    HB_E_HEX = 5,
    HB_E_SUM = 6,
    HB_E_FIELDS = 7
};

static inline uint8_t hb_checksum(const char *s, size_t n)
{
    uint8_t acc = 0;
    size_t i;
    for (i = 0; i < n; i++) {
        acc ^= (uint8_t)s[i];
    }
    return acc;
}

/* ------------------------------------------------------------------ line builder */
typedef struct {
    char buf[HB_MAX_LINE + 1];
    size_t len;
    int overflow;
} hb_line;

static inline void hb_line_char(hb_line *l, char c)
{
    if (l->len + 1 >= sizeof(l->buf)) {
        l->overflow = 1;
        return;
    }
    l->buf[l->len++] = c;
    l->buf[l->len] = '\0';
}

static inline void hb_line_str(hb_line *l, const char *s)
{
    while (*s) {
        hb_line_char(l, *s++);
    }
}

static inline void hb_line_start(hb_line *l, const char *type)
{
    l->len = 0;
    l->overflow = 0;
    l->buf[0] = '\0';
    hb_line_char(l, '$');
    hb_line_str(l, type);
}

/* decimal digits of v into l, at least min_digits (zero padded) */
static inline void hb_line_digits(hb_line *l, uint32_t v, int min_digits)
{
    char tmp[10];
    int n = 0;
    do {
        tmp[n++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v != 0u && n < 10);
    while (n < min_digits && n < 10) {
        tmp[n++] = '0';
    }
    while (n > 0) {
        hb_line_char(l, tmp[--n]);
    }
}

static inline void hb_line_u32(hb_line *l, uint32_t v)
{
    hb_line_char(l, ',');
    hb_line_digits(l, v, 1);
}

static inline void hb_line_field(hb_line *l, const char *s)
{
    hb_line_char(l, ',');
    hb_line_str(l, s);
}

/* fixed point: value / 10^decimals with exactly `decimals` digits after the point */
static inline void hb_line_fixed(hb_line *l, uint32_t v, uint32_t scale, int decimals)
{
    hb_line_char(l, ',');
    hb_line_digits(l, v / scale, 1);
    hb_line_char(l, '.');
    hb_line_digits(l, v % scale, decimals);
}

static inline void hb_line_e4(hb_line *l, uint32_t p_e4) { hb_line_fixed(l, p_e4, 10000u, 4); }
static inline void hb_line_mhz(hb_line *l, uint32_t mhz) { hb_line_fixed(l, mhz, 1000u, 3); }

/* append "*HH\n"; returns the line length, 0 if it did not fit */
static inline size_t hb_line_end(hb_line *l)
{
    static const char hex[] = "0123456789ABCDEF";
    uint8_t sum = hb_checksum(l->buf + 1, l->len - 1);
    hb_line_char(l, '*');
    hb_line_char(l, hex[sum >> 4]);
    hb_line_char(l, hex[sum & 0x0f]);
    hb_line_char(l, '\n');
    if (l->overflow || l->len > HB_MAX_LINE) {
        return 0;
    }
    return l->len;
}

/* ------------------------------------------------------------------ receiving */
/* Byte-by-byte line assembly in a fixed buffer. A line longer than HB_MAX_LINE is discarded
 * whole (counted in `overflows`) and the stream resynchronises at the next '\n'. */
typedef struct {
    char buf[HB_MAX_LINE + 1];
    size_t len;
    int skipping;
    uint32_t overflows;
} hb_linebuf;

/* Feed one byte; returns 1 and sets line and n (without the '\n') when a line is complete. */
static inline int hb_rx_byte(hb_linebuf *r, char c, const char **line, size_t *n)
{
    if (c == '\n') {
        if (r->skipping) {
            r->skipping = 0;
            return 0;
        }
        if (r->len + 1 > HB_MAX_LINE) {
            r->overflows++;
            r->len = 0;
            return 0;
        }
        r->buf[r->len] = '\0';
        *line = r->buf;
        *n = r->len;
        r->len = 0;
        return 1;
    }
    if (r->skipping) {
        return 0;
    }
    if (r->len + 1 >= HB_MAX_LINE + 1) { /* this byte plus '\n' would exceed the limit */
        r->overflows++;
        r->len = 0;
        r->skipping = 1;
        return 0;
    }
    r->buf[r->len++] = c;
    return 0;
}

/* A checked line split into fields (pointers into `body`). */
typedef struct {
    char body[HB_MAX_LINE + 1];
    const char *field[HB_MAX_FIELDS];
    int n;
    size_t garbage; /* bytes before the last '$' */
} hb_msg;

static inline int hb_hexval(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

/* Check the frame of one line (n bytes, no '\n'; a trailing '\r' is ignored) and split it. */
static inline int hb_unframe(const char *line, size_t n, hb_msg *m)
{
    size_t start, i, body_len;
    int hi, lo;
    int found = 0;
    if (n > 0 && line[n - 1] == '\r') {
        n--;
    }
    start = 0;
    for (i = n; i > 0; i--) {
        if (line[i - 1] == '$') {
            start = i - 1;
            found = 1;
            break;
        }
    }
    if (!found) {
        return HB_E_NODOLLAR;
    }
    m->garbage = start;
    line += start;
    n -= start;
    if (n + 1 > HB_MAX_LINE) {
        return HB_E_TOOLONG;
    }
    if (n < 4 || line[n - 3] != '*') {
        return HB_E_NOSUM;
    }
    body_len = n - 4;
    for (i = 0; i < body_len; i++) {
        char c = line[1 + i];
        if ((unsigned char)c < 0x20 || (unsigned char)c > 0x7e || c == '*') {
            return HB_E_CHAR;
        }
    }
    hi = hb_hexval(line[n - 2]);
    lo = hb_hexval(line[n - 1]);
    if (hi < 0 || lo < 0) {
        return HB_E_HEX;
    }
    if ((uint8_t)(hi * 16 + lo) != hb_checksum(line + 1, body_len)) {
        return HB_E_SUM;
    }
    m->n = 0;
    m->field[m->n++] = m->body;
    for (i = 0; i < body_len; i++) {
        char c = line[1 + i];
        if (c == ',') {
            m->body[i] = '\0';
            if (m->n >= HB_MAX_FIELDS) {
                return HB_E_FIELDS;
            }
            m->field[m->n++] = m->body + i + 1;
        } else {
            m->body[i] = c;
        }
    }
    m->body[body_len] = '\0';
    return HB_OK;
}

/* ------------------------------------------------------------------ field parsers */
/* "[0-9]{1,max_digits}" with value <= max; returns 1 on success */
static inline int hb_parse_uint(const char *s, int max_digits, uint32_t max, uint32_t *out)
{
    uint64_t v = 0;
    int n = 0;
    if (*s == '\0') {
        return 0;
    }
    while (*s) {
        if (*s < '0' || *s > '9' || ++n > max_digits) {
            return 0;
        }
        v = v * 10u + (uint64_t)(*s - '0');
        s++;
    }
    if (v > max) {
        return 0;
    }
    *out = (uint32_t)v;
    return 1;
}

/* "[0-9]{1,int_digits}(.[0-9]{1,decimals})?" scaled by 10^decimals (host input syntax) */
static inline int hb_parse_fixed(const char *s, int int_digits, int decimals, uint32_t *out)
{
    uint32_t whole = 0, frac = 0;
    int n = 0, k = 0;
    while (*s >= '0' && *s <= '9') {
        if (++n > int_digits) {
            return 0;
        }
        whole = whole * 10u + (uint32_t)(*s - '0');
        s++;
    }
    if (n == 0) {
        return 0;
    }
    if (*s == '.') {
        s++;
        while (*s >= '0' && *s <= '9') {
            if (++k > decimals) {
                return 0;
            }
            frac = frac * 10u + (uint32_t)(*s - '0');
            s++;
        }
        if (k == 0) {
            return 0;
        }
    }
    if (*s != '\0') {
        return 0;
    }
    while (k < decimals) {
        frac *= 10u;
        k++;
    }
    {
        uint32_t scale = 1;
        int i;
        for (i = 0; i < decimals; i++) {
            scale *= 10u;
        }
        *out = whole * scale + frac;
    }
    return 1;
}

/* "[A-Z]{1,8}" */
static inline int hb_is_verb(const char *s)
{
    int n = 0;
    if (*s == '\0') {
        return 0;
    }
    while (*s) {
        if (*s < 'A' || *s > 'Z' || ++n > 8) {
            return 0;
        }
        s++;
    }
    return 1;
}

static inline int hb_streq(const char *a, const char *b)
{
    while (*a && *a == *b) {
        a++;
        b++;
    }
    return *a == *b;
}

#endif /* HBMA_PROTO_H */
