/*
 * hbma_rig.ino - rig firmware for the Arduino Portenta Machine Control (softact).
 *
 * Speaks the softact rig protocol (docs/PROTOCOL.md) over the USB serial port:
 *   ANALOG OUT 0 (0-10 V)   -> SMC ITV0010 set-point input (10 V = 1 bar)
 *   ANALOG IN 0 (0-10 V)    <- RS 175-4984 pressure sensor (0-1 bar = 0-10 V)
 *   DIGITAL OUT 0 (24 V)    -> sync LED in the camera's view
 *
 * All protocol logic (line parser, formatter, command handling, sampling, LED blinks and the
 * heartbeat watchdog that vents to 0 bar when no command arrived for 1 s) lives in the plain C
 * headers hbma_device.h / hbma_proto.h, which the host tests compile with gcc and run on the same
 * transcripts as the Python simulator. This file only wires the hardware to them.
 *
 * Safety layers: the host refuses set points outside its range (default 0-0.25 bar); the
 * firmware refuses set points above HB_P_MAX_E4 (0.3 bar) and vents after 1 s without commands;
 * the hardware watchdog resets a hung MCU, and the outputs come up at 0 V after any reset.
 *
 * Libraries: Arduino_PortentaMachineControl (board package "Arduino Mbed OS Portenta Boards").
 * Never open this port at 1200 baud: that puts the board into its bootloader.
 */
#include <Arduino_PortentaMachineControl.h>
#include <mbed.h>

#include "hbma_device.h"

static const int REGULATOR_AO = 0;
static const int SENSOR_AI = 0;
static const int SPARE_AI = 1;           /* unconnected input: noise for the boot id */
static const int LED_DO = 0;
static const float VOLTS_PER_E4 = 10.0f / 10000.0f; /* 10 V per bar on the regulator input */
static const uint32_t HW_WATCHDOG_MS = 2000;

static hb_device dev;

/* micros() extended to 64 bits (loop() runs far more often than once per 71 minutes) */
static uint64_t now_us64(void)
{
    static uint32_t last = 0;
    static uint64_t high = 0;
    uint32_t t = micros();
    if (t < last) {
        high += (uint64_t)1 << 32;
    }
    last = t;
    return high | t;
}

static uint16_t io_read_adc(void *ctx)
{
    (void)ctx;
    return (uint16_t)MachineControl_AnalogIn.read(SENSOR_AI);
}

static void io_set_output(void *ctx, uint32_t p_e4)
{
    (void)ctx;
    MachineControl_AnalogOut.write(REGULATOR_AO, (float)p_e4 * VOLTS_PER_E4);
}

static void io_set_led(void *ctx, int on)
{
    (void)ctx;
    MachineControl_DigitalOutputs.write(LED_DO, on ? HIGH : LOW);
}

static void io_write(void *ctx, const char *s, size_t n)
{
    (void)ctx;
    if (Serial) { /* nobody listening: drop, never block the control loop */
        Serial.write((const uint8_t *)s, n);
    }
}

void setup()
{
    MachineControl_AnalogOut.begin();
    MachineControl_AnalogOut.setPeriod(REGULATOR_AO, 4); /* 250 Hz PWM behind the filter */
    MachineControl_AnalogOut.write(REGULATOR_AO, 0.0f);
    MachineControl_AnalogIn.begin(SensorType::V_0_10);
    MachineControl_DigitalOutputs.begin(true);
    MachineControl_DigitalOutputs.writeAll(0);
    Serial.begin(115200); /* USB CDC: the rate is nominal */

    /* a boot id that differs from boot to boot: chip id, input noise and start-up jitter */
    uint32_t boot_id = HAL_GetUIDw0() ^ (HAL_GetUIDw1() << 7) ^ micros();
    for (int i = 0; i < 8; i++) {
        boot_id = boot_id * 1664525u + 1013904223u + MachineControl_AnalogIn.read(SPARE_AI);
    }

    static const hb_io io = {NULL, io_read_adc, io_set_output, io_set_led, io_write};
    hb_init(&dev, &io, boot_id, now_us64());
    mbed::Watchdog::get_instance().start(HW_WATCHDOG_MS);
}

void loop()
{
    uint64_t now = now_us64();
    while (Serial.available() > 0) {
        hb_rx(&dev, (char)Serial.read(), now);
    }
    hb_poll(&dev, now);
    mbed::Watchdog::get_instance().kick();
}
