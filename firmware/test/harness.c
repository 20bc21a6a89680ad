/*
 * Host test harness for the rig firmware's C headers.
 *
 *   harness selftest        unit checks of hbma_proto.h; prints "selftest: N checks passed"
 *   harness run SCRIPT      drives hbma_device.h from a transcript script; device output bytes
 *                           go to stdout, hardware effects ("OUT <p_e4>", "LED <0|1>") to stderr
 *
 * Script lines (the same files are replayed through softact.rig.firmware_sim.Firmware by
 * tests/test_rig_firmware.py, which compares both outputs with each other and with the
 * script's `expect` lines):
 *   boot <boot_id, 8 hex digits> <t_us>   power up at t_us (announces HELLO)
 *   adc <counts>                          sensor reading from now on
 *   at <t_us>                             advance the clock, running every timer due on the way
 *   send <text>                           host bytes; escapes \n \r \\ \xHH
 *   expect <text>                         (checked by the Python side) one device line
 *   effect OUT <p_e4> | LED <0|1>         (checked by the Python side) one hardware effect
 *   # ...                                 comment
 *
 * Build: gcc -std=c99 -Wall -Wextra -Werror -pedantic -I../hbma_rig harness.c -o harness
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hbma_device.h"

static uint16_t g_adc;

static uint16_t io_read_adc(void *ctx) { (void)ctx; return g_adc; }
static void io_set_output(void *ctx, uint32_t p_e4) { (void)ctx; fprintf(stderr, "OUT %lu\n", (unsigned long)p_e4); }
static void io_set_led(void *ctx, int on) { (void)ctx; fprintf(stderr, "LED %d\n", on); }
static void io_write(void *ctx, const char *s, size_t n) { (void)ctx; fwrite(s, 1, n, stdout); }

static int g_checks;
static int g_failed;

#define CHECK(cond)                                                                   \
    do {                                                                              \
        g_checks++;                                                                   \
        if (!(cond)) {                                                                \
            g_failed++;                                                               \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
        }                                                                             \
    } while (0)

static int unframe_str(const char *s, hb_msg *m) { return hb_unframe(s, strlen(s), m); }

static int selftest(void)
{
    hb_msg m;
    hb_line l;
    hb_linebuf rx;
    uint32_t v;
    const char *line;
    size_t n;
    int i, got;
    char longline[200];

    /* checksum: XOR of the body */
    CHECK(hb_checksum("PING,7", 6) == 0x0B);
    CHECK(hb_checksum("", 0) == 0);

    /* formatter */
    hb_line_start(&l, "SET");
    hb_line_u32(&l, 3);
    hb_line_e4(&l, 1250);
    CHECK(hb_line_end(&l) == 17);
    CHECK(strcmp(l.buf, "$SET,3,0.1250*69\n") == 0);
    hb_line_start(&l, "STREAM");
    hb_line_u32(&l, 2);
    hb_line_u32(&l, 1);
    hb_line_mhz(&l, 7500);
    hb_line_end(&l);
    CHECK(strcmp(l.buf, "$STREAM,2,1,7.500*1F\n") == 0);
    hb_line_start(&l, "S");
    hb_line_u32(&l, 4294967295u);
    hb_line_e4(&l, 0);
    hb_line_e4(&l, 999999);
    hb_line_end(&l);
    CHECK(strcmp(l.buf, "$S,4294967295,0.0000,99.9999*42\n") == 0);
    CHECK(hb_unframe(l.buf, l.len - 1, &m) == HB_OK && m.n == 4
          && strcmp(m.field[1], "4294967295") == 0 && strcmp(m.field[3], "99.9999") == 0);
    /* a line that does not fit is refused */
    hb_line_start(&l, "S");
    for (i = 0; i < 30; i++) {
        hb_line_u32(&l, 1234567);
    }
    CHECK(hb_line_end(&l) == 0);

    /* unframe: good, garbage prefix, CR, each error */
    CHECK(unframe_str("$PING,7*0B", &m) == HB_OK && m.n == 2 && strcmp(m.field[0], "PING") == 0
          && strcmp(m.field[1], "7") == 0 && m.garbage == 0);
    CHECK(unframe_str("\x01\xff#$PING,7*0B\r", &m) == HB_OK && m.garbage == 3);
    CHECK(unframe_str("PING,7*0B", &m) == HB_E_NODOLLAR);
    CHECK(unframe_str("$PING,7", &m) == HB_E_NOSUM);
    CHECK(unframe_str("$PING,7*0b", &m) == HB_E_HEX);
    CHECK(unframe_str("$PING,7*0C", &m) == HB_E_SUM);
    CHECK(unframe_str("$PI\x01NG,7*0A", &m) == HB_E_CHAR);
    CHECK(unframe_str("$A,1,2,3,4,5,6,7,8,9,10,11,12*00", &m) != HB_OK);
    CHECK(unframe_str("$*00", &m) == HB_OK && m.n == 1 && m.field[0][0] == '\0');

    /* field parsers */
    CHECK(hb_parse_uint("65535", 5, 65535u, &v) && v == 65535u);
    CHECK(!hb_parse_uint("65536", 5, 65535u, &v));
    CHECK(!hb_parse_uint("123456", 5, 999999u, &v));
    CHECK(!hb_parse_uint("", 5, 10u, &v));
    CHECK(!hb_parse_uint("1a", 5, 100u, &v));
    CHECK(hb_parse_fixed("0.125", 2, 4, &v) && v == 1250u);
    CHECK(hb_parse_fixed("12", 2, 4, &v) && v == 120000u);
    CHECK(hb_parse_fixed("0.0001", 2, 4, &v) && v == 1u);
    CHECK(!hb_parse_fixed("0.00001", 2, 4, &v));
    CHECK(!hb_parse_fixed("123.0", 2, 4, &v));
    CHECK(!hb_parse_fixed(".5", 2, 4, &v));
    CHECK(!hb_parse_fixed("5.", 2, 4, &v));
    CHECK(!hb_parse_fixed("-1", 2, 4, &v));
    CHECK(hb_parse_fixed("7.5", 3, 3, &v) && v == 7500u);
    CHECK(hb_is_verb("STREAM") && !hb_is_verb("stream") && !hb_is_verb("TOOLONGVB") && !hb_is_verb(""));
    CHECK(hb_adc_to_e4(0) == 0u && hb_adc_to_e4(61290) == 10000u && hb_adc_to_e4(65535) == 10693u);

    /* receiver: split lines, CR, overflow and resynchronisation */
    memset(&rx, 0, sizeof(rx));
    got = 0;
    for (i = 0; "$PI"[i]; i++) got += hb_rx_byte(&rx, "$PI"[i], &line, &n);
    CHECK(got == 0);
    for (i = 0; "NG,7*0B\n"[i]; i++) got += hb_rx_byte(&rx, "NG,7*0B\n"[i], &line, &n);
    CHECK(got == 1 && n == 10 && memcmp(line, "$PING,7*0B", 10) == 0);
    memset(longline, 'x', sizeof(longline));
    got = 0;
    for (i = 0; i < 150; i++) got += hb_rx_byte(&rx, longline[i], &line, &n);
    got += hb_rx_byte(&rx, '\n', &line, &n);
    CHECK(got == 0 && rx.overflows == 1u);
    for (i = 0; i < 119; i++) got += hb_rx_byte(&rx, 'y', &line, &n);
    got += hb_rx_byte(&rx, '\n', &line, &n);
    CHECK(got == 1 && n == 119 && rx.overflows == 1u); /* exactly HB_MAX_LINE with '\n' */
    for (i = 0; i < 120; i++) got += hb_rx_byte(&rx, 'z', &line, &n);
    got += hb_rx_byte(&rx, '\n', &line, &n);
    CHECK(got == 1 && rx.overflows == 2u); /* one byte too many */

    printf("selftest: %d checks passed\n", g_checks - g_failed);
    if (g_failed) {
        fprintf(stderr, "selftest: %d of %d checks FAILED\n", g_failed, g_checks);
        return 1;
    }
    return 0;
}

static size_t unescape(const char *s, char *out)
{
    size_t n = 0;
    while (*s) {
        if (s[0] == '\\' && s[1]) {
            s++;
            if (*s == 'n') {
                out[n++] = '\n';
            } else if (*s == 'r') {
                out[n++] = '\r';
            } else if (*s == '\\') {
                out[n++] = '\\';
            } else if (*s == 'x' && s[1] && s[2]) {
                char hex[3] = {s[1], s[2], '\0'};
                out[n++] = (char)strtol(hex, NULL, 16);
                s += 2;
            } else {
                out[n++] = *s;
            }
            s++;
        } else {
            out[n++] = *s++;
        }
    }
    return n;
}

static void advance(hb_device *d, uint64_t t)
{
    uint64_t due;
    while (hb_next_deadline(d, &due) && due <= t) {
        hb_poll(d, due);
    }
    hb_poll(d, t);
}

static int run(const char *path)
{
    FILE *f = fopen(path, "r");
    char buf[1024], bytes[1024];
    hb_device dev;
    hb_io io = {NULL, io_read_adc, io_set_output, io_set_led, io_write};
    int booted = 0, lineno = 0;
    uint64_t now = 0;
    if (!f) {
        fprintf(stderr, "cannot open %s\n", path);
        return 2;
    }
    while (fgets(buf, sizeof(buf), f)) {
        size_t len = strlen(buf);
        lineno++;
        while (len > 0 && (buf[len - 1] == '\n' || buf[len - 1] == '\r')) {
            buf[--len] = '\0';
        }
        if (len == 0 || buf[0] == '#' || strncmp(buf, "expect ", 7) == 0
            || strncmp(buf, "effect ", 7) == 0) {
            continue;
        }
        if (strncmp(buf, "boot ", 5) == 0) {
            unsigned long boot;
            unsigned long long t;
            if (sscanf(buf + 5, "%lx %llu", &boot, &t) != 2) {
                goto bad;
            }
            now = (uint64_t)t;
            hb_init(&dev, &io, (uint32_t)boot, now);
            booted = 1;
        } else if (strncmp(buf, "adc ", 4) == 0) {
            g_adc = (uint16_t)strtoul(buf + 4, NULL, 10);
        } else if (booted && strncmp(buf, "at ", 3) == 0) {
            unsigned long long t = strtoull(buf + 3, NULL, 10);
            if ((uint64_t)t < now) {
                goto bad;
            }
            now = (uint64_t)t;
            advance(&dev, now);
        } else if (booted && strncmp(buf, "send ", 5) == 0) {
            size_t i, n = unescape(buf + 5, bytes);
            for (i = 0; i < n; i++) {
                hb_rx(&dev, bytes[i], now);
            }
            hb_poll(&dev, now);
        } else {
            goto bad;
        }
        fflush(stdout);
        fflush(stderr);
    }
    fclose(f);
    return 0;
bad:
    fprintf(stderr, "%s:%d: bad script line: %s\n", path, lineno, buf);
    fclose(f);
    return 2;
}

int main(int argc, char **argv)
{
    if (argc == 2 && strcmp(argv[1], "selftest") == 0) {
        return selftest();
    }
    if (argc == 3 && strcmp(argv[1], "run") == 0) {
        return run(argv[2]);
    }
    fprintf(stderr, "usage: %s selftest | run SCRIPT\n", argv[0]);
    return 2;
}
