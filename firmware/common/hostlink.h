/* The host link both firmwares share: reading the reset cause at boot, the hardware watchdog, and
 * the framed USART0 link of framing.h (receive ring, STOP from the receive interrupt, un-stuffing
 * into frames; transmit ring, stuffing and CRC).
 *
 * Included once, by each firmware's main source after its config.h and protocol.h. Everything
 * here is static, so it is compiled inside the firmware as if written there: the compiler inlines
 * and lays it out per firmware, and the interrupts keep their latency. The firmware supplies:
 *   config.h: HOST_BAUD, and WATCHDOG_TIMEOUT (a WDTO_ value: half the time to the reset);
 *   on_stop_byte(): from the receive interrupt, for every STOP byte, before it is queued;
 *   on_rx_overflow(): from the receive interrupt, for a byte the full ring had to drop;
 *   handle_frame(frame, n, overlong): from parse_received(), for every frame between two FLAGs
 *     that no STOP came after: seq, type, payload and CRC as received, unchecked; `overlong`
 *     when it was longer than MAX_PAYLOAD + 4 (only the first bytes are kept);
 *   and its own watchdog interrupt (WDT_vect), which ends by setting watchdog_mark to
 *   WATCHDOG_MARK. */
#ifndef HOSTLINK_H
#define HOSTLINK_H

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <stdbool.h>
#include <stdint.h>
#include <util/atomic.h>
#include <util/crc16.h>

#include "framing.h"

static void on_stop_byte(void);
static void on_rx_overflow(void);
static void handle_frame(const uint8_t *frame, uint8_t n, bool overlong);

/* USART0 is the host's port; a chip with one USART (the ATmega328P) names its vectors without the 0. */
#ifdef USART0_RX_vect
#define HOST_RX_vect USART0_RX_vect
#define HOST_UDRE_vect USART0_UDRE_vect
#else
#define HOST_RX_vect USART_RX_vect
#define HOST_UDRE_vect USART_UDRE_vect
#endif

/* MCUSR's reset flags: PORF, EXTRF, BORF, WDRF, and JTRF on chips with JTAG (the ATmega2560). */
#ifdef JTRF
#define RESET_CAUSE_BITS 0x1F
#else
#define RESET_CAUSE_BITS 0x0F
#endif

/* ---- watchdog: cleared before anything else, or a watchdog reset would loop ---------------- */
#define WATCHDOG_MARK 0x57D06A1Bul   /* 32 bits: random RAM after power-up is not mistaken for it */
uint8_t reset_cause __attribute__((section(".noinit")));
/* Written by the watchdog's interrupt just before the reset it announces; .noinit, so neither
 * the reset, the bootloader nor the C start-up clears it. Read and cleared at boot. */
volatile uint32_t watchdog_mark __attribute__((section(".noinit")));

/* Which reset brought us here. Optiboot copies MCUSR into r2 and clears it before starting the
 * application; the Mega's stock stk500v2 bootloader clears it and passes nothing, so power-up,
 * brown-out and the reset pin cannot be told apart there. A watchdog reset is known anyway,
 * by the mark its interrupt left (unless the firmware hung with interrupts off: then only MCUSR
 * can tell, where the bootloader leaves it). */
void early_boot(void) __attribute__((naked, used, section(".init3")));
void early_boot(void) {
#if defined(BOOTLOADER_OPTIBOOT)
    uint8_t passed;
    __asm__ volatile("mov %0, r2" : "=r"(passed));
    reset_cause = passed & RESET_CAUSE_BITS;
#elif defined(BOOTLOADER_NONE)
    reset_cause = MCUSR & RESET_CAUSE_BITS;
#else
    reset_cause = RESET_CAUSE_UNKNOWN;
#endif
    if (watchdog_mark == WATCHDOG_MARK) reset_cause |= RESET_CAUSE_WATCHDOG;
    watchdog_mark = 0;
    MCUSR = 0;
    wdt_disable();
}

/* Interrupt-and-reset mode (WDE and WDIE): a timeout runs WDT_vect first, then resets. */
static void start_watchdog(void) {
    wdt_enable(WATCHDOG_TIMEOUT);
    WDTCSR |= _BV(WDIE);  /* needs no timed sequence; interrupts are still off here */
}

/* ---- rings, shared with the USART0 interrupts --------------------------------------------- */
#define RX_SIZE 128                      /* power of two */
static volatile uint8_t rx_ring[RX_SIZE];
static volatile uint8_t rx_head, rx_tail;
#define TX_SIZE 128
static volatile uint8_t tx_ring[TX_SIZE];
static volatile uint8_t tx_head, tx_tail;

static volatile uint8_t stops_received;  /* STOP bytes seen by the receive interrupt */
static uint8_t stops_parsed;             /* STOP markers the main loop took from the receive ring */

ISR(HOST_RX_vect) {
    uint8_t byte = UDR0;
    if (byte == STOP) {
        on_stop_byte();
        stops_received++;  /* and a marker in the ring, so that what came before it is dropped */
    }
    uint8_t next = (rx_head + 1) & (RX_SIZE - 1);
    if (next == rx_tail) {  /* full: the frame it breaks fails its CRC */
        on_rx_overflow();
        return;
    }
    rx_ring[rx_head] = byte;
    rx_head = next;
}

ISR(HOST_UDRE_vect) {
    if (tx_head == tx_tail) {
        UCSR0B &= ~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_ring[tx_tail];
    tx_tail = (tx_tail + 1) & (TX_SIZE - 1);
}

/* ---- sending (main loop) ------------------------------------------------------------------ */
static void tx_byte(uint8_t byte) {
    uint8_t next = (tx_head + 1) & (TX_SIZE - 1);
    while (next == tx_tail) wdt_reset();  /* drains at the line rate: bounded */
    tx_ring[tx_head] = byte;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        tx_head = next;
        UCSR0B |= _BV(UDRIE0);
    }
}

static void tx_stuffed(uint8_t byte, uint16_t *crc) {
    if (crc) *crc = _crc_xmodem_update(*crc, byte);
    if (byte == FLAG || byte == ESC || byte == STOP) {
        tx_byte(ESC);
        byte ^= 0x20;
    }
    tx_byte(byte);
}

static void send_frame(uint8_t seq, uint8_t type, const uint8_t *payload, uint8_t n) {
    uint16_t crc = 0;
    tx_byte(FLAG);
    tx_stuffed(seq, &crc);
    tx_stuffed(type, &crc);
    for (uint8_t i = 0; i < n; i++) tx_stuffed(payload[i], &crc);
    tx_stuffed(crc >> 8, 0);
    tx_stuffed(crc & 0xFF, 0);
    tx_byte(FLAG);
}

/* big-endian fields */
static uint8_t *put16(uint8_t *p, uint16_t v) {
    *p++ = v >> 8;
    *p++ = v & 0xFF;
    return p;
}

static uint16_t get16(const uint8_t *p) { return ((uint16_t)p[0] << 8) | p[1]; }

/* ---- receiving (main loop) ---------------------------------------------------------------- */
/* Un-stuffs received bytes into frames; a FLAG ends one frame and starts the next. A STOP
 * marker drops the frame in progress: nothing sent before a STOP is acted on after it. */
static void parse_received(void) {
    static uint8_t frame[MAX_PAYLOAD + 4];
    static uint8_t n;
    static bool escaped, overlong;
    while (rx_tail != rx_head) {
        uint8_t byte = rx_ring[rx_tail];
        rx_tail = (rx_tail + 1) & (RX_SIZE - 1);
        if (byte == STOP) {
            stops_parsed++;
            n = 0;
            escaped = overlong = false;
            continue;
        }
        if (byte == FLAG) {
            if ((n || overlong) && stops_parsed == stops_received) handle_frame(frame, n, overlong);
            n = 0;
            escaped = overlong = false;
            continue;
        }
        if (byte == ESC) {
            escaped = true;
            continue;
        }
        if (escaped) {
            byte ^= 0x20;
            escaped = false;
        }
        if (n < sizeof frame)
            frame[n++] = byte;
        else
            overlong = true;
    }
    if (stops_parsed != stops_received) {  /* a marker the full ring could not take */
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
            if (rx_tail == rx_head) stops_parsed = stops_received;
        }
        n = 0;
    }
}

/* 8N1 at HOST_BAUD, double speed (U2X0): 115200 baud is 2.1 % off at 16 MHz, not 3.5 %. */
static void start_host_link(void) {
    UCSR0A = _BV(U2X0);
    UBRR0 = (F_CPU + 4 * HOST_BAUD) / (8 * HOST_BAUD) - 1;
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

#endif
