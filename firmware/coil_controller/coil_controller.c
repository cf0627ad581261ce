/* Coil controller of the millirobot rig: an Arduino Mega 2560 (ATmega2560, 16 MHz) that plays
 * the walking-gait field waveform through six SyRen25 motor drivers, one per coil.
 *
 * The host sends calibration and gait parameters over USART0 (protocol.h); Timer1 samples
 * the waveform at 1.2 kHz; every sample becomes six coil currents, each clamped to the
 * compiled-in limit (config.h) and streamed to its driver in SyRen packetized serial on
 * USART1-3, one coil pair per bus. Safety does not depend on the host:
 *   - every current and field is clamped to config.h before it reaches a driver;
 *   - the Timer1 interrupt zeroes the outputs when no valid frame came for HOST_DEADLINE_MS;
 *   - a STOP byte zeroes them from the receive interrupt, before any parsing, and latches until
 *     ARM: a frame that arrived before the STOP is never acted on;
 *   - the e-stop input zeroes and latches them from the sample clock; once released, the
 *     drivers (whose supply the e-stop cut) are bauded again before anything can drive;
 *   - each coil's I^2 t above its continuous rating is summed every sample, and every output
 *     zeroes and latches when one coil has used its heat budget;
 *   - the hardware watchdog resets a hung board, which streams zeros again straight after. It
 *     runs in interrupt-and-reset mode: its interrupt zeroes the duties and leaves a mark in
 *     RAM that survives the reset, so the next banner says "watchdog" whatever the bootloader
 *     did to MCUSR.
 * SyRen25s have no serial timeout of their own in packetized mode: they hold the last
 * command while their line is silent, so the buses never stop; every packet carries the
 * latest duty, zero when idle.
 * The waveform arithmetic is fixed point (a quarter-wave sine table, 32-bit integers): the AVR
 * has no floating-point unit and no divider, and a sample has 833 us for everything. Every
 * division happens once per gait or calibration; a sample only multiplies and shifts. Pin 13
 * (PB7, the board's LED) is high while a sample is computed: a scope on it shows the time. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <util/atomic.h>
#include <util/crc16.h>
#include <util/delay.h>

#include "config.h"
#include "protocol.h"
#include "hostlink.h"

#ifdef TEST_HOOKS
/* Simulation builds only (make TEST_HOOKS=1, which `make flash` refuses): the main loop hangs. */
#define MSG_TEST_HANG 'X'
#endif

#define TICKS_PER_MS(ms) ((uint32_t)(ms) * SAMPLE_RATE_HZ / 1000)
#define DEADLINE_TICKS TICKS_PER_MS(HOST_DEADLINE_MS)
#define DUTY_LIMIT ((int32_t)COIL_LIMIT_MA * 127 / COIL_FULL_SCALE_MA)  /* floor: never above the limit */

/* Waveform breakpoints as fractions of the period in 1/65536 (gaitctl/systems/millirobot/waveform.py). */
#define RELAXED 13107u   /* 0.20 */
#define RISEN 26214u     /* 0.40 */
#define ROTATED 45875u   /* 0.70 */
#define FALLEN 62259u    /* 0.95 */
#define RELAXED_FIELD_UT 4000  /* the relaxed phase's field, or B_max when that is lower */
#define Q 14                   /* fraction bits of the per-gait slopes */
#define GAIN_SHIFT 20          /* fraction bits of the per-coil duty gains */
#define GAIN_MAX (0x7FFFFFFFL / (FIELD_LIMIT_UT * 3L / 2))  /* |gain x field| stays inside 32 bits */
#define HEAT_PER_A2S ((int64_t)127 * 127 * SAMPLE_RATE_HZ * 1000000 / ((int64_t)COIL_FULL_SCALE_MA * COIL_FULL_SCALE_MA))
#define ESTOP_PRESSED() (PINE & _BV(PE4))
#define SAMPLE_PIN_ON() (PORTB |= _BV(PB7))
#define SAMPLE_PIN_OFF() (PORTB &= ~_BV(PB7))

/* ---- shared with interrupts --------------------------------------------------------------- */
static volatile uint8_t state = STATE_IDLE;
static volatile bool fault_pending;
static volatile uint32_t ticks;
static volatile uint32_t last_host_tick;
static volatile int8_t duty[COILS];     /* signed SyRen value, -127..127, read by the bus ISRs */
static volatile uint8_t rebaud_buses;   /* bit b: bus b sends the bauding byte next */
static volatile bool estop_active;      /* pressed, or released but the drivers not yet bauded */
static volatile uint16_t estop_released_ticks;
static volatile int32_t heat[COILS];    /* excess duty^2 x samples above the continuous rating */
static int32_t heat_budget, continuous_duty_sq;  /* written by the main loop with interrupts off */
static volatile bool rx_overflow;       /* the receive ring dropped a byte: FLAG_RX_OVERFLOW */

/* ---- owned by the main loop ---------------------------------------------------------------- */
static bool calibrated;
static int32_t duty_y[COILS], duty_z[COILS];  /* duty per uT of field along y and z, Q20 */
/* the gait, precomputed: magnitude and angle are straight lines between breakpoints */
static int16_t b_max_ut, relaxed_ut;
static int32_t relax_slope, rise_slope, fall_slope, turn_slope;  /* per phase unit, Q14 */
static uint16_t turn1, turn2;                 /* alpha1, alpha2 in 1/65536 turn */
static uint32_t phase, phase_step;
static uint16_t periods_wanted, periods_done;
static int8_t drive_coil = -1, drive_duty;    /* MSG_DRIVE: one coil, steady; -1 plays the gait */
static uint32_t drive_left;
static uint32_t samples;
static uint32_t sample_ticks;
static uint8_t flags;
static uint32_t peak_raw;                     /* largest requested duty, Q20 */
static uint16_t rejected;
static int16_t sine_table[257];  /* quarter wave, Q15 */

static uint32_t now_ticks(void) {
    uint32_t t;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { t = ticks; }
    return t;
}

static void zero_outputs(uint8_t new_state) {
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        for (uint8_t k = 0; k < COILS; k++) duty[k] = 0;
        if (state < STATE_STOPPED) state = new_state;  /* a latched stop stays latched */
    }
}

/* Interrupt context only: every output to zero now, latched in `why`. */
static void trip(uint8_t why) {
    for (uint8_t k = 0; k < COILS; k++) duty[k] = 0;
    if (state != STATE_ESTOP && state != STATE_HOT) state = why;  /* the stronger latch stays */
    fault_pending = true;
}

/* ---- SyRen buses (USART1-3) ------------------------------------------------------------------ */
typedef struct {
    uint8_t packet[4];
    uint8_t next;      /* byte of packet to send next; 4 = build a new one */
    uint8_t coil;      /* coil of this bus whose turn it is (0 or 1) */
} bus_t;
static bus_t buses[3];

static void syren_packet(uint8_t *packet, uint8_t address, uint8_t command, uint8_t value) {
    packet[0] = address;
    packet[1] = command;
    packet[2] = value;
    packet[3] = (uint8_t)(address + command + value) & 0x7F;
}

/* The next byte for bus b: the pair's coils alternate, each packet carrying the latest duty. */
static uint8_t bus_next_byte(uint8_t b) {
    bus_t *bus = &buses[b];
    if (bus->next >= 4 && (rebaud_buses & _BV(b))) {  /* between packets: the drivers' supply is back */
        rebaud_buses &= ~_BV(b);
        return 0xAA;
    }
    if (bus->next >= 4) {
        uint8_t k = 2 * b + bus->coil;
        int8_t d = duty[k];
        syren_packet(bus->packet, SYREN_FIRST_ADDRESS + k, d < 0 ? 1 : 0, (uint8_t)(d < 0 ? -d : d));
        bus->coil ^= 1;
        bus->next = 0;
    }
    return bus->packet[bus->next++];
}

ISR(USART1_UDRE_vect) { UDR1 = bus_next_byte(0); }
ISR(USART2_UDRE_vect) { UDR2 = bus_next_byte(1); }
ISR(USART3_UDRE_vect) { UDR3 = bus_next_byte(2); }

#define UBRR_OF(baud) ((F_CPU + 8 * (baud)) / (16 * (baud)) - 1)

static void bus_write_blocking(volatile uint8_t *ucsra, volatile uint8_t *udr, uint8_t byte) {
    while (!(*ucsra & _BV(UDRE1))) wdt_reset();
    *udr = byte;
}

static void syren_start(void) {
    volatile uint8_t *ucsra[3] = {&UCSR1A, &UCSR2A, &UCSR3A};
    volatile uint8_t *ucsrb[3] = {&UCSR1B, &UCSR2B, &UCSR3B};
    volatile uint8_t *udr[3] = {&UDR1, &UDR2, &UDR3};
    UBRR1 = UBRR2 = UBRR3 = UBRR_OF(SYREN_BAUD);
    for (uint8_t b = 0; b < 3; b++) {
        *ucsrb[b] = _BV(TXEN1);
        bus_write_blocking(ucsra[b], udr[b], 0xAA);  /* bauding byte: ignored once a driver has its rate */
        buses[b].next = 4;
        *ucsrb[b] |= _BV(UDRIE1);  /* from now on the bus streams duties without pause */
    }
}

/* ---- host link (USART0) ------------------------------------------------------------------ */
static void on_stop_byte(void) { trip(STATE_STOPPED); }

static void on_rx_overflow(void) { rx_overflow = true; }

static uint16_t continuous_ma = COIL_CONTINUOUS_MA, heat_a2s = COIL_HEAT_A2S;  /* as the host asked */

static void send_banner(uint8_t seq) {
    uint8_t payload[24], *p = payload;
    *p++ = PROTOCOL_VERSION;
    *p++ = FIRMWARE_MAJOR;
    *p++ = FIRMWARE_MINOR;
    *p++ = COILS;
    *p++ = SYREN_FIRST_ADDRESS;
    p = put16(p, SAMPLE_RATE_HZ);
    p = put16(p, COIL_LIMIT_MA);
    p = put16(p, COIL_FULL_SCALE_MA);
    p = put16(p, FIELD_LIMIT_UT);
    p = put16(p, MAX_FREQUENCY_MHZ);
    p = put16(p, HOST_DEADLINE_MS);
    p = put16(p, COIL_CONTINUOUS_MA);
    p = put16(p, COIL_HEAT_A2S);
    *p++ = reset_cause;
    send_frame(seq, MSG_BANNER, payload, p - payload);
}

static void send_ack(uint8_t seq, uint8_t type) {
    uint8_t payload[2] = {type, flags};
    send_frame(seq, MSG_ACK, payload, 2);
}

static void send_error(uint8_t seq, uint8_t type, uint8_t code) {
    uint8_t payload[2] = {type, code};
    rejected++;
    send_frame(seq, MSG_ERROR, payload, 2);
}

static int32_t hottest(void) {
    int32_t most = 0;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        for (uint8_t k = 0; k < COILS; k++)
            if (heat[k] > most) most = heat[k];
    }
    return most;
}

static void send_telemetry(uint8_t seq) {
    uint8_t payload[19], *p = payload;
    *p++ = state;
    *p++ = flags;
    uint32_t n = samples;
    p = put16(p, n >> 16);
    p = put16(p, n & 0xFFFF);
    p = put16(p, periods_done);
    p = put16(p, rejected);
    uint32_t ma = (uint32_t)(((uint64_t)peak_raw * COIL_FULL_SCALE_MA / 127) >> GAIN_SHIFT);
    p = put16(p, ma > 0xFFFF ? 0xFFFF : ma);
    for (uint8_t k = 0; k < COILS; k++) *p++ = (uint8_t)duty[k];
    int32_t most = hottest();
    *p++ = heat_budget > 0 ? (uint8_t)((int64_t)most * 100 / heat_budget) : 0;
    send_frame(seq, MSG_TELEMETRY, payload, p - payload);
}

/* ---- commands ------------------------------------------------------------------------------ */
/* Refuses (and answers) a command that would drive while a stop is latched. */
static bool refused_while_latched(uint8_t seq, uint8_t type) {
    uint8_t s = state;
    if (s == STATE_ESTOP) send_error(seq, type, ERR_ESTOP);
    else if (s == STATE_STOPPED || s == STATE_HOT) send_error(seq, type, ERR_STOPPED);
    else return false;
    return true;
}

static int32_t duty_gain(int16_t gain) {  /* 0.1 mA per mT -> duty per uT, Q20 */
    return (int32_t)(((int64_t)gain * 127 << GAIN_SHIFT) / (10000LL * COIL_FULL_SCALE_MA));
}

static void set_heat_limits(uint16_t cont_ma, uint16_t a2s) {
    continuous_ma = cont_ma < COIL_CONTINUOUS_MA ? cont_ma : COIL_CONTINUOUS_MA;
    heat_a2s = a2s < COIL_HEAT_A2S ? a2s : COIL_HEAT_A2S;
    int32_t c = (int32_t)continuous_ma * 127 / COIL_FULL_SCALE_MA;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        continuous_duty_sq = c * c;
        heat_budget = (int32_t)(heat_a2s * HEAT_PER_A2S);
    }
}

static void calibrate(uint8_t seq, const uint8_t *p, uint8_t n) {
    if (n != 4 * COILS + 4) {
        send_error(seq, MSG_CALIBRATE, ERR_LENGTH);
        return;
    }
    int32_t y[COILS], z[COILS];
    for (uint8_t k = 0; k < COILS; k++) {
        y[k] = duty_gain((int16_t)get16(p + 4 * k));
        z[k] = duty_gain((int16_t)get16(p + 4 * k + 2));
        if (y[k] > GAIN_MAX || y[k] < -GAIN_MAX || z[k] > GAIN_MAX || z[k] < -GAIN_MAX) {
            send_error(seq, MSG_CALIBRATE, ERR_VALUE);
            return;
        }
    }
    zero_outputs(STATE_IDLE);
    for (uint8_t k = 0; k < COILS; k++) {
        duty_y[k] = y[k];
        duty_z[k] = z[k];
    }
    set_heat_limits(get16(p + 4 * COILS), get16(p + 4 * COILS + 2));
    calibrated = true;
    send_ack(seq, MSG_CALIBRATE);
}

static void arm(uint8_t seq) {
    uint8_t code = 0;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (estop_active) code = ERR_ESTOP;
        else if (stops_parsed != stops_received) code = ERR_STOPPED;  /* a STOP came after this frame */
        else {
            for (uint8_t k = 0; k < COILS; k++)
                if (heat[k] > heat_budget / 2) code = ERR_HOT;
        }
        if (!code && (state == STATE_STOPPED || state == STATE_HOT)) state = STATE_IDLE;
    }
    if (code) send_error(seq, MSG_ARM, code);
    else send_ack(seq, MSG_ARM);
}

static int32_t slope(int32_t rise, uint16_t run) { return (rise << Q) / run; }

/* Starts what gait() or drive() prepared, unless a stop latched meanwhile (the STOP byte can
 * arrive while they compute); answers either way. */
static void start_playing(uint8_t seq, uint8_t type) {
    phase = 0;
    periods_done = 0;
    samples = 0;
    bool started = false;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (state < STATE_STOPPED && stops_parsed == stops_received) {
            sample_ticks = ticks;
            state = STATE_PLAYING;
            started = true;
        }
    }
    if (started) send_ack(seq, type);
    else send_error(seq, type, ERR_STOPPED);
}

static void gait(uint8_t seq, const uint8_t *p, uint8_t n) {
    if (n != 10) {
        send_error(seq, MSG_GAIT, ERR_LENGTH);
        return;
    }
    if (!calibrated) {
        send_error(seq, MSG_GAIT, ERR_NOT_CALIBRATED);
        return;
    }
    uint16_t b = get16(p), f = get16(p + 2), periods = get16(p + 8);
    int32_t a1 = (int16_t)get16(p + 4), a2 = (int16_t)get16(p + 6);
    /* |alpha2 - alpha1| past 327.67 deg would not fit the 16 bits the host's range allows */
    int32_t sweep = a2 - a1;
    if (f == 0 || periods == 0 || a1 < -18000 || a1 > 18000 || a2 < -18000 || a2 > 18000 || sweep > 32767 ||
        sweep < -32767) {
        send_error(seq, MSG_GAIT, ERR_VALUE);
        return;
    }
    if (refused_while_latched(seq, MSG_GAIT)) return;
    zero_outputs(STATE_IDLE);
    flags = 0;
    if (b > FIELD_LIMIT_UT) {
        b = FIELD_LIMIT_UT;
        flags |= FLAG_FIELD_CLAMPED;
    }
    if (f > MAX_FREQUENCY_MHZ) {
        f = MAX_FREQUENCY_MHZ;
        flags |= FLAG_FREQUENCY_CLAMPED;
    }
    b_max_ut = b;
    relaxed_ut = b < RELAXED_FIELD_UT ? b : RELAXED_FIELD_UT;
    relax_slope = slope(relaxed_ut, RELAXED);
    rise_slope = slope(b_max_ut - relaxed_ut, RISEN - RELAXED);
    fall_slope = slope(b_max_ut, FALLEN - ROTATED);
    int32_t t1 = a1 * 65536 / 36000, sweep_turns = sweep * 65536 / 36000;
    turn1 = (uint16_t)t1;
    turn2 = (uint16_t)(t1 + sweep_turns);
    turn_slope = slope(sweep_turns, ROTATED - RISEN);
    phase_step = (uint32_t)(((uint64_t)f << 32) / ((uint32_t)SAMPLE_RATE_HZ * 1000));
    periods_wanted = periods;
    drive_coil = -1;
    peak_raw = 0;
    start_playing(seq, MSG_GAIT);
}

static void drive(uint8_t seq, const uint8_t *p, uint8_t n) {
    if (n != 5) {
        send_error(seq, MSG_DRIVE, ERR_LENGTH);
        return;
    }
    uint8_t coil = p[0];
    int32_t ma = (int16_t)get16(p + 1);
    uint16_t ms = get16(p + 3);
    if (coil >= COILS || ms == 0 || ms > MAX_DRIVE_MS) {
        send_error(seq, MSG_DRIVE, ERR_VALUE);
        return;
    }
    if (refused_while_latched(seq, MSG_DRIVE)) return;
    zero_outputs(STATE_IDLE);
    flags = 0;
    int32_t size = ma < 0 ? -ma : ma;
    int32_t d = (size * 127 + COIL_FULL_SCALE_MA / 2) / COIL_FULL_SCALE_MA;
    if (d > DUTY_LIMIT) {
        d = DUTY_LIMIT;
        flags |= FLAG_CURRENT_CLAMPED;
    }
    drive_coil = coil;
    drive_duty = (int8_t)(ma < 0 ? -d : d);
    drive_left = (uint32_t)ms * SAMPLE_RATE_HZ / 1000;
    periods_wanted = 0;
    peak_raw = (uint32_t)size * 127 / COIL_FULL_SCALE_MA << GAIN_SHIFT;
    start_playing(seq, MSG_DRIVE);
}

static void handle_frame(const uint8_t *frame, uint8_t n, bool overlong) {
    uint8_t seq = n ? frame[0] : 0, type = n > 1 ? frame[1] : 0;
    if (overlong || n < 4) {
        send_error(seq, type, ERR_LENGTH);
        return;
    }
    uint16_t crc = 0;
    for (uint8_t i = 0; i < n - 2; i++) crc = _crc_xmodem_update(crc, frame[i]);
    if (crc != get16(frame + n - 2)) {
        send_error(seq, 0, ERR_CRC);
        return;
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { last_host_tick = ticks; }  /* the Timer1 ISR reads it */
    const uint8_t *payload = frame + 2;
    uint8_t len = n - 4;
    switch (type) {
    case MSG_QUERY: send_banner(seq); break;
    case MSG_CALIBRATE: calibrate(seq, payload, len); break;
    case MSG_ARM: arm(seq); break;
    case MSG_GAIT: gait(seq, payload, len); break;
    case MSG_DRIVE: drive(seq, payload, len); break;
    case MSG_HEARTBEAT: send_telemetry(seq); break;
    case MSG_ZERO:
        zero_outputs(STATE_IDLE);
        send_ack(seq, MSG_ZERO);
        break;
#ifdef TEST_HOOKS
    case MSG_TEST_HANG:
        for (;;) {}  /* a bug's endless loop, interrupts on: what the watchdog is for */
#endif
    default: send_error(seq, type, ERR_TYPE);
    }
}

/* ---- waveform (fixed point, no division) ------------------------------------------------- */
/* sin of a phase in 1/65536 turn, Q15, from the quarter-wave table with linear interpolation. */
static int16_t sine(uint16_t turn) {
    uint8_t quadrant = turn >> 14;
    uint16_t within = turn & 0x3FFF;  /* 0..16383 in the quadrant */
    if (quadrant & 1) within = 0x4000 - within;
    uint16_t index = within >> 6, frac = within & 63;
    int16_t v = sine_table[index];
    if (index < 256) v += (int16_t)(((int32_t)(sine_table[index + 1] - v) * frac) >> 6);
    return quadrant & 2 ? -v : v;
}

static int32_t along(int32_t slope_q, uint16_t from) { return (slope_q * (int32_t)from) >> Q; }

static int32_t magnitude_ut(uint16_t u) {
    if (u < RELAXED) return along(relax_slope, u);
    if (u < RISEN) return relaxed_ut + along(rise_slope, u - RELAXED);
    if (u < ROTATED) return b_max_ut;
    if (u < FALLEN) return b_max_ut - along(fall_slope, u - ROTATED);
    return 0;
}

static uint16_t turn_at(uint16_t u) {
    if (u < RISEN) return turn1;
    if (u < ROTATED) return turn1 + (uint16_t)along(turn_slope, u - RISEN);
    return turn2;
}

static void next_duties(int8_t *next) {
    if (drive_coil >= 0) {
        for (uint8_t k = 0; k < COILS; k++) next[k] = k == drive_coil ? drive_duty : 0;
        return;
    }
    uint16_t u = phase >> 16;
    int32_t m = magnitude_ut(u);
    if (m < 0) m = 0;
    uint16_t turn = turn_at(u);
    int32_t by = (m * sine(turn + 0x4000)) >> 15, bz = (m * sine(turn)) >> 15;
    for (uint8_t k = 0; k < COILS; k++) {
        int32_t raw = duty_y[k] * by + duty_z[k] * bz;  /* duty, Q20 */
        uint32_t size = raw < 0 ? -raw : raw;
        if (size > peak_raw) peak_raw = size;
        /* clamped as a duty, not a current, so rounding cannot carry it past the limit */
        int32_t d = (size + (1UL << (GAIN_SHIFT - 1))) >> GAIN_SHIFT;
        if (d > DUTY_LIMIT) {
            d = DUTY_LIMIT;
            flags |= FLAG_CURRENT_CLAMPED;
        }
        next[k] = (int8_t)(raw < 0 ? -d : d);
    }
}

static void play_sample(void) {
    SAMPLE_PIN_ON();
    int8_t next[COILS];
    next_duties(next);
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (state == STATE_PLAYING)  /* an interrupt may have zeroed the outputs meanwhile */
            for (uint8_t k = 0; k < COILS; k++) duty[k] = next[k];
    }
    samples++;
    if (drive_coil >= 0) {
        if (--drive_left == 0) zero_outputs(STATE_DONE);
    } else {
        uint32_t before = phase;
        phase += phase_step;
        if (phase < before && ++periods_done >= periods_wanted) zero_outputs(STATE_DONE);
    }
    SAMPLE_PIN_OFF();
}

/* ---- Timer1: the sample clock, the host-silence deadline, the e-stop, coil heating -------- */
static void watch_estop(void) {
    if (ESTOP_PRESSED()) {
        estop_released_ticks = 0;
        if (!estop_active || state != STATE_ESTOP) {
            estop_active = true;
            rebaud_buses = 0;
            for (uint8_t k = 0; k < COILS; k++) duty[k] = 0;
            state = STATE_ESTOP;
            fault_pending = true;
        }
    } else if (estop_active && rebaud_buses == 0) {
        /* released: the drivers' supply is back; they start deaf, so wait, then baud them */
        if (++estop_released_ticks == TICKS_PER_MS(ESTOP_RELEASE_MS + SYREN_POWER_UP_MS)) rebaud_buses = 0x07;
        else if (estop_released_ticks > TICKS_PER_MS(ESTOP_RELEASE_MS + SYREN_POWER_UP_MS)) {
            estop_active = false;  /* every bus has sent its bauding byte: latched as a STOP */
            state = STATE_STOPPED;
        }
    }
}

static void add_heat(void) {
    for (uint8_t k = 0; k < COILS; k++) {
        int16_t d = duty[k];
        int32_t h = heat[k] + (int32_t)(d * d) - continuous_duty_sq;
        heat[k] = h < 0 ? 0 : h;
        if (h > heat_budget && d) trip(STATE_HOT);
    }
}

ISR(TIMER1_COMPA_vect) {
    ticks++;
    if (state == STATE_PLAYING && ticks - last_host_tick > DEADLINE_TICKS) trip(STATE_TRIPPED);
    watch_estop();
    add_heat();
}

/* The firmware hung: the main loop stopped resetting the watchdog. The reset follows one timeout
 * later (the hardware cleared WDIE on entry, and nothing sets it again); meanwhile the buses
 * stream zeros, so the drivers hold zero, not the last duty, through the reset and the boot. */
ISR(WDT_vect) {
    for (uint8_t k = 0; k < COILS; k++) duty[k] = 0;
    watchdog_mark = WATCHDOG_MARK;
}

static void start_sample_clock(void) {
    TCCR1A = 0;
    TCCR1B = _BV(WGM12) | _BV(CS10);  /* CTC, no prescaler */
    OCR1A = (uint16_t)((F_CPU + SAMPLE_RATE_HZ / 2) / SAMPLE_RATE_HZ - 1);  /* 16 MHz / 13333 = 1200.03 Hz */
    TIMSK1 = _BV(OCIE1A);
}

int main(void) {
    start_watchdog();
    DDRB |= _BV(PB7);   /* the sample pin */
    PORTE |= _BV(PE4);  /* the e-stop input's pull-up */
    /* after power-up, a brown-out or an unknown reset the drivers may be starting too; after the
     * watchdog's they kept their supply, and wait for nothing (their last duty was zero) */
    if (!(reset_cause & RESET_CAUSE_WATCHDOG) && (reset_cause & (_BV(PORF) | _BV(BORF) | RESET_CAUSE_UNKNOWN)))
        for (uint16_t ms = 0; ms < SYREN_POWER_UP_MS; ms++) {
            _delay_ms(1);
            wdt_reset();
        }
    state = STATE_STOPPED;  /* nothing drives until the host has armed the board */
    set_heat_limits(COIL_CONTINUOUS_MA, COIL_HEAT_A2S);
    syren_start();  /* zeros on every bus first, before anything else after a reset */
    sei();
    for (uint16_t i = 0; i <= 256; i++) {
        sine_table[i] = (int16_t)lround(32767.0 * sin(M_PI / 2 * i / 256.0));
        wdt_reset();
    }
    start_host_link();
    start_sample_clock();
    send_banner(0);
    for (;;) {
        wdt_reset();
        parse_received();
        for (uint32_t t = now_ticks(); sample_ticks != t;) {
            if (state == STATE_PLAYING) play_sample();
            sample_ticks++;
        }
        if (fault_pending) {
            fault_pending = false;
            uint8_t s = state;
            send_frame(0, MSG_FAULT, &s, 1);
        }
        if (rx_overflow) {
            rx_overflow = false;
            flags |= FLAG_RX_OVERFLOW;
        }
        cli();
        if (rx_tail == rx_head && sample_ticks == ticks && !fault_pending) {
            sleep_enable();
            sei();
            sleep_cpu();  /* until the next interrupt: sample clock, host byte, or bus */
            sleep_disable();
        }
        sei();
    }
}
