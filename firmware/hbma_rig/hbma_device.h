/*
 * hbma_device.h - the rig firmware's logic as a hardware-free state machine.
 *
 * The sketch (hbma_rig.ino) only wires hardware to the four callbacks of hb_io and calls
 * hb_rx() for every received byte and hb_poll() from loop(); the host harness
 * (firmware/test/harness.c) drives the very same code from a script.
 * softact.rig.firmware_sim.Firmware is the Python twin of this file: both must produce identical bytes for identical input
 * (checked by tests/test_rig_firmware.py). Specification: docs/PROTOCOL.md.
 *
 * Time is a 64-bit microsecond counter supplied by the caller; device times on the wire are
 * milliseconds modulo 2^32.
 */
#ifndef HBMA_DEVICE_H
#define HBMA_DEVICE_H

#include "hbma_proto.h"

#define HB_FW_NAME "hbma_rig"
#define HB_FW_VERSION "1.0.0"
#ifndef HB_P_MAX_E4
#define HB_P_MAX_E4 3000u /* firmware's hard pressure limit: 0.3 bar */
#endif
#define HB_WDT_MS 1000u   /* vent when no valid command arrived for this long */
/* sensor: 0-10 V for 0-1 bar on a 16-bit input with a 3.0 V reference behind the 0.28057
 * divider of the Machine Control, i.e. 61290 counts per bar */
#define HB_ADC_NUM 10000u
#define HB_ADC_DEN 61290u
#define HB_RATE_MIN_MHZ 100u
#define HB_RATE_MAX_MHZ 50000u
#define HB_BLINK_MIN_MS 10u
#define HB_BLINK_MAX_MS 10000u
#define HB_BLINK_MAX_COUNT 20u

typedef struct {
    void *ctx;
    uint16_t (*read_adc)(void *ctx);                   /* pressure sensor, raw counts */
    void (*set_output)(void *ctx, uint32_t p_e4);      /* regulator set point, 0.1 mbar */
    void (*set_led)(void *ctx, int on);                /* sync LED */
    void (*write)(void *ctx, const char *s, size_t n); /* serial out */
} hb_io;

typedef struct {
    hb_io io;
    hb_linebuf rx;
    uint32_t boot_id;
    uint64_t now_us;
    uint32_t rx_lines, rx_bad, tx_samples, wdt_trips, seq;
    uint32_t setpoint_e4;
    char state; /* I idle, A active, V vented by command, W vented by watchdog */
    int led;
    int streaming;
    uint32_t rate_mhz, period_us;
    uint64_t next_sample_us;
    int wdt_armed;
    uint64_t last_rx_us;
    uint32_t blink_edges_left, blink_on_ms, blink_off_ms;
    uint64_t next_edge_us;
} hb_device;

static inline uint32_t hb_t_ms(const hb_device *d) { return (uint32_t)((d->now_us / 1000u) & 0xffffffffu); }

static inline uint32_t hb_adc_to_e4(uint32_t adc)
{
    return (uint32_t)(((uint64_t)adc * HB_ADC_NUM + HB_ADC_DEN / 2u) / HB_ADC_DEN);
}

static inline void hb_send(hb_device *d, hb_line *l)
{
    size_t n = hb_line_end(l);
    if (n > 0) {
        d->io.write(d->io.ctx, l->buf, n);
    }
}

static inline void hb_hello_fields(hb_device *d, hb_line *l)
{
    static const char hex[] = "0123456789ABCDEF";
    char boot[9];
    int i;
    for (i = 0; i < 8; i++) {
        boot[i] = hex[(d->boot_id >> (28 - 4 * i)) & 0x0fu];
    }
    boot[8] = '\0';
    hb_line_u32(l, HB_PROTO_VERSION);
    hb_line_field(l, HB_FW_NAME);
    hb_line_field(l, HB_FW_VERSION);
    hb_line_field(l, boot);
    hb_line_e4(l, HB_P_MAX_E4);
    hb_line_u32(l, HB_WDT_MS);
}

static inline void hb_set_led(hb_device *d, int on)
{
    hb_line l;
    if (d->led == on) {
        return;
    }
    d->led = on;
    d->io.set_led(d->io.ctx, on);
    hb_line_start(&l, "EV");
    hb_line_u32(&l, hb_t_ms(d));
    hb_line_field(&l, "LED");
    hb_line_u32(&l, (uint32_t)on);
    hb_send(d, &l);
}

static inline void hb_set_point(hb_device *d, uint32_t p_e4, char state)
{
    d->setpoint_e4 = p_e4;
    d->state = state;
    d->io.set_output(d->io.ctx, p_e4);
}

/* Boot: outputs safe, announce HELLO. */
static inline void hb_init(hb_device *d, const hb_io *io, uint32_t boot_id, uint64_t now_us)
{
    hb_line l;
    size_t i;
    char *p = (char *)d;
    for (i = 0; i < sizeof(*d); i++) {
        p[i] = 0;
    }
    d->io = *io;
    d->boot_id = boot_id;
    d->now_us = now_us;
    d->state = 'I';
    d->io.set_output(d->io.ctx, 0);
    d->io.set_led(d->io.ctx, 0);
    hb_line_start(&l, "HELLO");
    hb_hello_fields(d, &l);
    hb_send(d, &l);
}

static inline void hb_reply_start(hb_line *l, const char *kind, const char *id, const char *verb)
{
    hb_line_start(l, kind);
    hb_line_field(l, id);
    hb_line_field(l, verb);
}

static inline void hb_err(hb_device *d, const char *id, const char *verb, const char *code)
{
    hb_line l;
    hb_reply_start(&l, "ERR", id, verb);
    hb_line_field(&l, code);
    hb_send(d, &l);
}

static inline int hb_flag(const char *s, int *out)
{
    if ((s[0] == '0' || s[0] == '1') && s[1] == '\0') {
        *out = s[0] - '0';
        return 1;
    }
    return 0;
}

static inline void hb_command(hb_device *d, hb_msg *m)
{
    const char *verb = m->field[0];
    const char *id = m->field[1];
    const char *const *arg = m->field + 2;
    int nargs = m->n - 2;
    hb_line l;

    if (hb_streq(verb, "HELLO") || hb_streq(verb, "PING") || hb_streq(verb, "VENT")
        || hb_streq(verb, "STAT")) {
        if (nargs != 0) {
            hb_err(d, id, verb, "ARGS");
            return;
        }
        if (hb_streq(verb, "VENT")) {
            hb_set_point(d, 0, 'V');
        }
        hb_reply_start(&l, "OK", id, verb);
        if (hb_streq(verb, "HELLO")) {
            hb_hello_fields(d, &l);
        } else if (hb_streq(verb, "PING")) {
            hb_line_u32(&l, hb_t_ms(d));
        } else if (hb_streq(verb, "STAT")) {
            hb_line_u32(&l, d->rx_lines);
            hb_line_u32(&l, d->rx_bad);
            hb_line_u32(&l, d->tx_samples);
            hb_line_u32(&l, d->wdt_trips);
        }
        hb_send(d, &l);
    } else if (hb_streq(verb, "SET")) {
        uint32_t p;
        if (nargs != 1 || !hb_parse_fixed(arg[0], 2, 4, &p)) {
            hb_err(d, id, verb, "ARGS");
            return;
        }
        if (p > HB_P_MAX_E4) {
            hb_err(d, id, verb, "RANGE");
            return;
        }
        hb_set_point(d, p, 'A');
        hb_reply_start(&l, "OK", id, verb);
        hb_line_e4(&l, p);
        hb_send(d, &l);
    } else if (hb_streq(verb, "STREAM")) {
        int on;
        uint32_t mhz;
        if (nargs != 2 || !hb_flag(arg[0], &on) || !hb_parse_fixed(arg[1], 3, 3, &mhz)) {
            hb_err(d, id, verb, "ARGS");
            return;
        }
        if (mhz < HB_RATE_MIN_MHZ || mhz > HB_RATE_MAX_MHZ) {
            hb_err(d, id, verb, "RANGE");
            return;
        }
        if (on && (!d->streaming || d->rate_mhz != mhz)) {
            d->rate_mhz = mhz;
            d->period_us = (uint32_t)(1000000000u / mhz);
            d->next_sample_us = d->now_us;
        }
        d->streaming = on;
        hb_reply_start(&l, "OK", id, verb);
        hb_line_u32(&l, (uint32_t)on);
        hb_line_mhz(&l, mhz);
        hb_send(d, &l);
    } else if (hb_streq(verb, "LED")) {
        int on;
        if (nargs != 1 || !hb_flag(arg[0], &on)) {
            hb_err(d, id, verb, "ARGS");
            return;
        }
        if (d->blink_edges_left > 0) {
            hb_err(d, id, verb, "BUSY");
            return;
        }
        hb_reply_start(&l, "OK", id, verb);
        hb_line_u32(&l, (uint32_t)on);
        hb_send(d, &l);
        hb_set_led(d, on);
    } else if (hb_streq(verb, "BLINK")) {
        uint32_t on_ms, off_ms, count;
        if (nargs != 3 || !hb_parse_uint(arg[0], 5, 99999u, &on_ms)
            || !hb_parse_uint(arg[1], 5, 99999u, &off_ms)
            || !hb_parse_uint(arg[2], 5, 99999u, &count)) {
            hb_err(d, id, verb, "ARGS");
            return;
        }
        if (on_ms < HB_BLINK_MIN_MS || on_ms > HB_BLINK_MAX_MS || off_ms < HB_BLINK_MIN_MS
            || off_ms > HB_BLINK_MAX_MS || count < 1u || count > HB_BLINK_MAX_COUNT) {
            hb_err(d, id, verb, "RANGE");
            return;
        }
        if (d->blink_edges_left > 0 || d->led) {
            hb_err(d, id, verb, "BUSY");
            return;
        }
        hb_reply_start(&l, "OK", id, verb);
        hb_line_u32(&l, count);
        hb_send(d, &l);
        d->blink_on_ms = on_ms;
        d->blink_off_ms = off_ms;
        d->blink_edges_left = 2u * count - 1u;
        d->next_edge_us = d->now_us + 1000u * (uint64_t)on_ms;
        hb_set_led(d, 1);
    } else {
        hb_err(d, id, verb, "VERB");
    }
}

static inline void hb_line_in(hb_device *d, const char *line, size_t n)
{
    hb_msg m;
    uint32_t cid;
    if (hb_unframe(line, n, &m) != HB_OK || m.n < 2 || !hb_is_verb(m.field[0])
        || !hb_parse_uint(m.field[1], 5, 65535u, &cid) || cid == 0u) {
        d->rx_bad++;
        return;
    }
    d->rx_lines++;
    d->last_rx_us = d->now_us;
    d->wdt_armed = 1;
    hb_command(d, &m);
}

/* One received byte at time now_us. */
static inline void hb_rx(hb_device *d, char c, uint64_t now_us)
{
    const char *line;
    size_t n;
    uint32_t before = d->rx.overflows;
    d->now_us = now_us;
    if (hb_rx_byte(&d->rx, c, &line, &n)) {
        hb_line_in(d, line, n);
    }
    d->rx_bad += d->rx.overflows - before;
}

/* Timers at time now_us: watchdog, LED blink, sampling (in that order). */
static inline void hb_poll(hb_device *d, uint64_t now_us)
{
    hb_line l;
    d->now_us = now_us;
    if (d->wdt_armed && now_us - d->last_rx_us >= 1000u * (uint64_t)HB_WDT_MS) {
        d->wdt_armed = 0;
        d->wdt_trips++;
        hb_set_point(d, 0, 'W');
        hb_line_start(&l, "EV");
        hb_line_u32(&l, hb_t_ms(d));
        hb_line_field(&l, "WDT");
        hb_send(d, &l);
    }
    if (d->blink_edges_left > 0 && now_us >= d->next_edge_us) {
        int on = !d->led;
        d->blink_edges_left--;
        d->next_edge_us = now_us + 1000u * (uint64_t)(on ? d->blink_on_ms : d->blink_off_ms);
        hb_set_led(d, on);
    }
    if (d->streaming && now_us >= d->next_sample_us) {
        uint16_t adc = d->io.read_adc(d->io.ctx);
        hb_line_start(&l, "S");
        hb_line_u32(&l, d->seq);
        hb_line_u32(&l, hb_t_ms(d));
        hb_line_e4(&l, d->setpoint_e4);
        hb_line_e4(&l, hb_adc_to_e4(adc));
        hb_line_u32(&l, adc);
        hb_line_u32(&l, (uint32_t)d->led);
        hb_line_char(&l, ',');
        hb_line_char(&l, d->state);
        hb_send(d, &l);
        d->seq++;
        d->tx_samples++;
        d->next_sample_us += d->period_us;
        if (d->next_sample_us <= now_us) { /* fell a whole period behind: restart the grid */
            d->next_sample_us = now_us + d->period_us;
        }
    }
}

/* Earliest time hb_poll has something to do; returns 0 if nothing is scheduled. */
static inline int hb_next_deadline(const hb_device *d, uint64_t *out)
{
    int any = 0;
    uint64_t t = 0;
    if (d->wdt_armed) {
        t = d->last_rx_us + 1000u * (uint64_t)HB_WDT_MS;
        any = 1;
    }
    if (d->blink_edges_left > 0 && (!any || d->next_edge_us < t)) {
        t = d->next_edge_us;
        any = 1;
    }
    if (d->streaming && (!any || d->next_sample_us < t)) {
        t = d->next_sample_us;
        any = 1;
    }
    *out = t;
    return any;
}

#endif /* HBMA_DEVICE_H */
