/* Valve controller of the soft arm rig: an ATmega328P (Arduino Uno or Nano, 16 MHz) that holds
 * six pneumatic chambers at the host's setpoints.
 *
 * Each chamber has a normally closed fill valve (from the regulated supply) and a normally open
 * vent valve (to atmosphere), each a solenoid switched by a logic-level MOSFET, and an
 * MPX5100GP-class gauge sensor on the ADC. Timer1 starts a scan of the six sensors 500 times a
 * second; the ADC interrupt reads them one after another and, after the sixth, decides every
 * valve: bang-bang with a 1 kPa hysteresis band (fill below it, vent above it, both closed
 * inside it). On/off solenoids cannot hold a duty between samples, and a PI on a duty would
 * need a PWM period far below the valves' 4 ms switching time; a relay with a band holds a
 * chamber within it without an integrator to wind up while latched.
 *
 * Safety does not depend on the host (config.h holds every number):
 *   - every setpoint is clamped to MAX_KPA on arrival and again every sample;
 *   - every chamber vents (fill closed, vent open) and latches until ARM on: a STOP byte (in the
 *     receive interrupt, before any parsing), host silence past HOST_DEADLINE_MS (sample clock),
 *     a chamber above OVER_PRESSURE_KPA or a sensor outside its valid range (ADC interrupt), and
 *     the watchdog's interrupt; the board boots vented and latched;
 *   - the hardware watchdog, in interrupt-and-reset mode, vents and resets a hung board and
 *     leaves a mark in RAM so the next banner says "watchdog" whatever the bootloader did;
 *   - vented is every valve pin low, which is also what a board in reset or unpowered gives:
 *     the valves' own springs vent the arm without the firmware. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <stdbool.h>
#include <stdint.h>
#include <util/atomic.h>
#include <util/crc16.h>

#include "config.h"
#include "protocol.h"
#include "hostlink.h"

#ifdef TEST_HOOKS
/* Simulation builds only (make TEST_HOOKS=1, which `make flash` refuses): the main loop hangs. */
#define MSG_TEST_HANG 'X'
#endif

#define MAX_DKPA ((int16_t)MAX_KPA * 10)
#define OVER_DKPA ((int16_t)OVER_PRESSURE_KPA * 10)
#define DEADLINE_TICKS ((uint32_t)HOST_DEADLINE_MS * SAMPLE_RATE_HZ / 1000)
#define MIN_OFF_SAMPLES ((VALVE_MIN_OFF_MS * SAMPLE_RATE_HZ + 999) / 1000)
#define ALL_CHAMBERS ((1 << CHAMBERS) - 1)

/* Pins: fill valve k on PD(2 + k) (Uno pins 2-7), vent valve k on PB(k) (pins 8-13), high =
 * energized: fill open, vent closed. Sensor k on ADC k (A0-A5). */
#define FILL_SHIFT 2
#define FILL_PINS (ALL_CHAMBERS << FILL_SHIFT)
#define VENT_PINS ALL_CHAMBERS

/* ---- shared with interrupts --------------------------------------------------------------- */
static volatile uint8_t state = STATE_VENTED;
static volatile uint8_t latch_reason, latch_chamber = NO_CHAMBER;
static volatile bool fault_pending;
static volatile uint32_t ticks, samples;
static volatile uint32_t last_host_tick;
static volatile int16_t setpoint[CHAMBERS];   /* 0.1 kPa, written by the main loop with interrupts off */
static volatile int16_t pressure[CHAMBERS];   /* 0.1 kPa, the last scan */
static volatile uint8_t sensor_faults;        /* bit k: chamber k's last reading was out of range */
static volatile uint8_t over_pressure;        /* bit k: chamber k's last reading was above OVER_PRESSURE_KPA */
static volatile uint8_t fill_open, vent_open = ALL_CHAMBERS;
static volatile uint16_t clamped;             /* setpoints above MAX_KPA, on arrival or in a sample */
static uint8_t off_left[2][CHAMBERS];         /* ADC interrupt only: samples a closed valve stays closed */
static uint16_t counts[CHAMBERS];
static uint8_t scanning;                      /* the chamber whose sensor is being converted */

/* ---- owned by the main loop ---------------------------------------------------------------- */
static uint16_t bad_frames;

/* ---- valves ------------------------------------------------------------------------------- */
static void write_valves(uint8_t fill, uint8_t vent) {
    fill_open = fill;
    vent_open = vent;
    PORTD = (PORTD & ~FILL_PINS) | (uint8_t)(fill << FILL_SHIFT);
    PORTB = (PORTB & ~VENT_PINS) | (uint8_t)(~vent & VENT_PINS);  /* energized = closed */
}

/* Every chamber to atmosphere, setpoints forgotten, latched until ARM; the first reason since
 * the last ARM is kept. Called from interrupts (or with them off). */
static void vent_all(uint8_t reason, uint8_t chamber) {
    write_valves(0, ALL_CHAMBERS);
    for (uint8_t k = 0; k < CHAMBERS; k++) setpoint[k] = 0;
    if (state == STATE_ACTIVE || latch_reason == REASON_NONE) {
        latch_reason = reason;
        latch_chamber = chamber;
        fault_pending = true;
    }
    state = STATE_VENTED;
}

static uint8_t first_bit(uint8_t bits) {
    for (uint8_t k = 0; k < CHAMBERS; k++)
        if (bits & (1 << k)) return k;
    return NO_CHAMBER;
}

/* One sample's decision, after the sixth conversion. */
static void control_step(void) {
    uint8_t bad = 0, over = 0;
    for (uint8_t k = 0; k < CHAMBERS; k++) {
        uint16_t c = counts[k];
        if (c < SENSOR_MIN_COUNTS || c > SENSOR_MAX_COUNTS) bad |= 1 << k;
        int16_t p = (int16_t)(((int32_t)c - SENSOR_ZERO_COUNTS) * SENSOR_DKPA_PER_COUNT_Q10 >> 10);
        pressure[k] = p;
        if (p > OVER_DKPA) over |= 1 << k;
    }
    sensor_faults = bad;
    over_pressure = over;
    samples++;
    if (bad) vent_all(REASON_SENSOR, first_bit(bad));
    else if (over) vent_all(REASON_OVER_PRESSURE, first_bit(over));
    if (state != STATE_ACTIVE) {
        write_valves(0, ALL_CHAMBERS);
        return;
    }
    uint8_t fill = 0, vent = 0;
    for (uint8_t k = 0; k < CHAMBERS; k++) {
        int16_t sp = setpoint[k];
        if (sp > MAX_DKPA) {  /* set on arrival already; a second check costs nothing */
            sp = setpoint[k] = MAX_DKPA;
            clamped++;
        }
        int16_t p = pressure[k];
        uint8_t bit = 1 << k;
        bool want_fill = sp > 0 && p < sp - HYSTERESIS_DKPA;
        bool want_vent = sp == 0 || p > sp + HYSTERESIS_DKPA;
        bool was_fill = fill_open & bit, was_vent = vent_open & bit;
        /* a valve closed less than VALVE_MIN_OFF_MS ago stays closed */
        if (want_fill && !was_fill && off_left[0][k]) want_fill = false;
        if (want_vent && !was_vent && off_left[1][k]) want_vent = false;
        if (was_fill && !want_fill) off_left[0][k] = MIN_OFF_SAMPLES;
        else if (off_left[0][k]) off_left[0][k]--;
        if (was_vent && !want_vent) off_left[1][k] = MIN_OFF_SAMPLES;
        else if (off_left[1][k]) off_left[1][k]--;
        if (want_fill) fill |= bit;
        if (want_vent) vent |= bit;
    }
    write_valves(fill, vent);
}

static void start_conversion(uint8_t channel) {
    ADMUX = _BV(REFS0) | channel;  /* AVCC reference */
    ADCSRA |= _BV(ADSC);
}

ISR(ADC_vect) {
    counts[scanning] = ADC;
    if (++scanning < CHAMBERS) {
        start_conversion(scanning);
        return;
    }
    scanning = 0;
    control_step();
}

/* ---- Timer1: the sample clock and the host-silence deadline -------------------------------- */
ISR(TIMER1_COMPA_vect) {
    ticks++;
    if (state == STATE_ACTIVE && ticks - last_host_tick > DEADLINE_TICKS) vent_all(REASON_HOST_SILENT, NO_CHAMBER);
    if (scanning == 0) start_conversion(0);  /* a scan takes 0.65 ms of the 2 ms sample */
}

/* The firmware hung: the main loop stopped resetting the watchdog. The sample interrupts still
 * run, so the state latches too, or the next sample would fill again. The reset follows one
 * timeout later. */
ISR(WDT_vect) {
    vent_all(REASON_WATCHDOG, NO_CHAMBER);
    watchdog_mark = WATCHDOG_MARK;
}

/* ---- host link (USART0) ------------------------------------------------------------------ */
static void on_stop_byte(void) { vent_all(REASON_STOP, NO_CHAMBER); }

static void on_rx_overflow(void) {}  /* the frame the dropped byte breaks fails its CRC */

static void send_banner(uint8_t seq) {
    uint8_t payload[15], *p = payload;
    *p++ = PROTOCOL_VERSION;
    *p++ = FIRMWARE_MAJOR;
    *p++ = FIRMWARE_MINOR;
    *p++ = CHAMBERS;
    p = put16(p, SAMPLE_RATE_HZ);
    p = put16(p, MAX_DKPA);
    p = put16(p, OVER_DKPA);
    p = put16(p, HOST_DEADLINE_MS);
    p = put16(p, HYSTERESIS_DKPA);
    *p++ = reset_cause;
    send_frame(seq, MSG_BANNER, payload, p - payload);
}

static void send_telemetry(uint8_t seq) {
    uint8_t payload[16 + 2 * CHAMBERS], *p = payload;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {  /* one sample's consistent picture */
        *p++ = state;
        *p++ = latch_reason;
        *p++ = latch_chamber;
        *p++ = sensor_faults;
        *p++ = fill_open;
        *p++ = vent_open;
        uint32_t s = samples;
        *p++ = s >> 24;
        *p++ = s >> 16;
        p = put16(p, s & 0xFFFF);
        p = put16(p, clamped);
        p = put16(p, bad_frames);
        for (uint8_t k = 0; k < CHAMBERS; k++) p = put16(p, (uint16_t)pressure[k]);
    }
    send_frame(seq, MSG_TELEMETRY, payload, p - payload);
}

static void send_ack(uint8_t seq, uint8_t type) { send_frame(seq, MSG_ACK, &type, 1); }

static void send_error(uint8_t seq, uint8_t type, uint8_t code) {
    uint8_t payload[2] = {type, code};
    send_frame(seq, MSG_ERROR, payload, 2);
}

static void arm(uint8_t seq) {
    uint8_t code = 0;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (stops_parsed != stops_received) code = ERR_STOPPED;  /* a STOP came after this frame */
        else if (sensor_faults) code = ERR_SENSOR;
        else if (over_pressure) code = ERR_OVER_PRESSURE;
        else {
            for (uint8_t k = 0; k < CHAMBERS; k++) setpoint[k] = 0;
            latch_reason = REASON_NONE;
            latch_chamber = NO_CHAMBER;
            last_host_tick = ticks;
            state = STATE_ACTIVE;
        }
    }
    if (code) send_error(seq, MSG_ARM, code);
    else send_ack(seq, MSG_ARM);
}

static void set_points(uint8_t seq, const uint8_t *p, uint8_t n) {
    if (n != 2 * CHAMBERS) {
        bad_frames++;
        send_error(seq, MSG_SET, ERR_LENGTH);
        return;
    }
    int16_t next[CHAMBERS];
    uint16_t over = 0;
    for (uint8_t k = 0; k < CHAMBERS; k++) {
        uint16_t v = get16(p + 2 * k);
        if (v > (uint16_t)MAX_DKPA) {
            v = MAX_DKPA;
            over++;
        }
        next[k] = (int16_t)v;
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        clamped += over;
        /* latched, or a STOP arrived behind this frame: nothing is taken */
        if (state == STATE_ACTIVE && stops_parsed == stops_received)
            for (uint8_t k = 0; k < CHAMBERS; k++) setpoint[k] = next[k];
    }
    send_telemetry(seq);
}

static void handle_frame(const uint8_t *frame, uint8_t n, bool overlong) {
    uint8_t seq = n ? frame[0] : 0, type = n > 1 ? frame[1] : 0;
    if (overlong || n < 4) {
        bad_frames++;
        send_error(seq, type, ERR_LENGTH);
        return;
    }
    uint16_t crc = 0;
    for (uint8_t i = 0; i < n - 2; i++) crc = _crc_xmodem_update(crc, frame[i]);
    if (crc != get16(frame + n - 2)) {
        bad_frames++;
        send_error(seq, 0, ERR_CRC);
        return;
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { last_host_tick = ticks; }  /* the Timer1 ISR reads it */
    const uint8_t *payload = frame + 2;
    uint8_t len = n - 4;
    switch (type) {
    case MSG_QUERY: send_banner(seq); break;
    case MSG_ARM: arm(seq); break;
    case MSG_SET: set_points(seq, payload, len); break;
    case MSG_READ: send_telemetry(seq); break;
#ifdef TEST_HOOKS
    case MSG_TEST_HANG:
        for (;;) {}  /* a bug's endless loop, interrupts on: what the watchdog is for */
#endif
    default:
        bad_frames++;
        send_error(seq, type, ERR_TYPE);
    }
}

static void start_sample_clock(void) {
    TCCR1A = 0;
    TCCR1B = _BV(WGM12) | _BV(CS11);  /* CTC, clock / 8 */
    OCR1A = (uint16_t)(F_CPU / 8 / SAMPLE_RATE_HZ - 1);  /* 2 MHz / 4000 = 500 Hz */
    TIMSK1 = _BV(OCIE1A);
}

static void start_sensors(void) {
    DIDR0 = ALL_CHAMBERS;  /* the sensor pins are analogue only */
    ADCSRA = _BV(ADEN) | _BV(ADIE) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0);  /* 125 kHz: 104 us a conversion */
}

int main(void) {
    start_watchdog();
    write_valves(0, ALL_CHAMBERS);  /* vented: every valve pin low, as in reset */
    DDRD |= FILL_PINS;
    DDRB |= VENT_PINS;
    latch_reason = reset_cause & RESET_CAUSE_WATCHDOG ? REASON_WATCHDOG : REASON_BOOT;
    state = STATE_VENTED;
    start_sensors();
    start_host_link();
    start_sample_clock();
    sei();
    send_banner(0);
    for (;;) {
        wdt_reset();
        parse_received();
        if (fault_pending) {
            uint8_t payload[2];
            ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
                fault_pending = false;
                payload[0] = latch_reason;
                payload[1] = latch_chamber;
            }
            send_frame(0, MSG_FAULT, payload, 2);
        }
        cli();
        if (rx_tail == rx_head && !fault_pending) {
            sleep_enable();
            sei();
            sleep_cpu();  /* until the next interrupt: sample clock, ADC, host byte */
            sleep_disable();
        }
        sei();
    }
}
