/* Hardware-in-the-loop harness: runs the real coil controller firmware in simavr as an
 * Arduino Mega 2560 whose USB serial port is a pseudo-terminal, and whose three SyRen buses
 * end in emulated SyRen25 drivers.
 *
 *   coil_harness FIRMWARE.elf [--link PATH] [--boot-ms N]
 *
 * Lines on stdin act on the board: `estop 1` presses the e-stop (which also cuts the drivers'
 * supply: they lose their output and their bauding), `estop 0` releases it (the drivers then
 * start, deaf for SYREN_BOOT_MS, and wait for a bauding byte), `reset` resets the board (a
 * watchdog or brown-out reset: through the bootloader, the port left open), `clock` prints a
 * clock line: read back, it says the board's time and that every line before it has been read.
 *
 * The host opens the pty (or the symlink PATH) exactly like /dev/ttyACM0. As on the board,
 * opening the port resets the AVR, which then sits in its bootloader for --boot-ms before the
 * firmware starts; bytes sent meanwhile are lost. Simulated time is paced to wall time, so the
 * firmware's deadlines are real deadlines. Each line on stdout is one event stamped with T, the
 * wall time in microseconds of CLOCK_MONOTONIC (Python's time.monotonic), and S, the board's
 * simulated time in microseconds:
 *   pty PATH | connect T S | disconnect T S | reset T S | baud T S BUS | clock T S
 *   out T S COIL VALUE      a driver's output changed (-127..127, as the SyRen would drive it)
 *   bad T S BUS             a SyRen packet with a wrong checksum
 *   lag T S MS              simulation fell behind wall time by MS (a loaded host), absorbed
 *   power T S ON            the drivers' supply went off (0) or came back (1)
 *   load T S N MAX MEAN     the samples computed in the last 0.25 s of board time: how many, and
 *                           the longest and mean in CPU cycles (pin 13 high, interrupts included)
 *
 * simavr's uart_pty part is not used: it feeds the UART from a second thread and misreads a
 * pty whose peer has closed, which is exactly the host-killed case tested here; this bridge
 * polls the pty from the simulation loop instead. */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_irq.h"

#include "config.h"

#define FREQUENCY 16000000UL
#define POLL_CYCLES 800                              /* 50 us of simulated time */
#define HOST_BYTE_CYCLES (FREQUENCY * 10 / HOST_BAUD) /* one byte at the line rate */
#define SYREN_BOOT_MS 500                            /* a driver is deaf this long after its supply returns */
#define LOAD_WINDOW_CYCLES (FREQUENCY / 4)

static volatile sig_atomic_t quitting;
static avr_t *avr;
static int master = -1;
static int connected;
static long long origin_us;  /* wall time of simulated cycle 0 */

static long long now_us(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (long long)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

static long long sim_us(void) { return (long long)(avr->cycle / (FREQUENCY / 1000000)); }

/* ---- emulated SyRen25 drivers ---------------------------------------------------------------- */
/* As in packetized serial mode: deaf until the bauding byte, then each valid packet for the
 * driver's address sets its output, which it holds for as long as its line is silent. */
typedef struct {
    int bauded;
    unsigned char packet[4];
    int n;
} syren_bus_t;

static syren_bus_t buses[3];
static int output[COILS];
static int powered = 1;
static avr_cycle_count_t deaf_until;  /* drivers starting after their supply returned */

static void set_output(int coil, int value) {
    if (output[coil] == value) return;
    output[coil] = value;
    printf("out %lld %lld %d %d\n", now_us(), sim_us(), coil, value);
}

static void syren_packet(int bus, const unsigned char *p) {
    if (((p[0] + p[1] + p[2]) & 0x7F) != p[3]) {
        printf("bad %lld %lld %d\n", now_us(), sim_us(), bus);
        return;
    }
    int coil = p[0] - SYREN_FIRST_ADDRESS;
    if (coil < 0 || coil >= COILS) return;  /* another driver's address */
    if (p[1] == 0 || p[1] == 1)  /* drive forward, backward; 2 and 3 (voltage limits) are not used */
        set_output(coil, p[1] == 0 ? p[2] : -(int)p[2]);
}

static void syren_byte(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    int bus = (int)(long)param;
    syren_bus_t *s = &buses[bus];
    unsigned char byte = value & 0xFF;
    if (!powered || avr->cycle < deaf_until) return;
    if (byte == 0xAA) {  /* the bauding byte: sets the rate of a driver that has none, else ignored */
        if (!s->bauded) printf("baud %lld %lld %d\n", now_us(), sim_us(), bus);
        s->bauded = 1;
        s->n = 5;
        return;
    }
    if (!s->bauded) return;  /* a SyRen ignores everything before its bauding byte */
    if (byte & 0x80) s->n = 0;  /* addresses have the top bit set; a packet starts with one */
    if (s->n < 4) s->packet[s->n++] = byte;
    if (s->n == 4) {
        syren_packet(bus, s->packet);
        s->n = 5;
    }
}

/* ---- the e-stop: the input pin, and the drivers' supply it cuts ------------------------------ */
static avr_irq_t *estop_pin;

/* Released, the normally closed contact holds the pin at GND; pressed, it opens and the
 * firmware's pull-up reads high. */
static void hold_estop_pin(int pressed) {
    avr_ioport_external_t wiring = {.name = 'E', .mask = 1 << 4, .value = pressed ? 1 << 4 : 0};
    avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL('E'), &wiring);
    avr_raise_irq(estop_pin, pressed);
}

static void press_estop(int pressed) {
    hold_estop_pin(pressed);
    powered = !pressed;
    printf("power %lld %lld %d\n", now_us(), sim_us(), powered);
    if (pressed) {
        memset(buses, 0, sizeof buses);  /* unpowered drivers forget their bauding */
        for (int k = 0; k < COILS; k++) set_output(k, 0);
    } else {
        deaf_until = avr->cycle + FREQUENCY / 1000 * SYREN_BOOT_MS;
    }
}

/* ---- CPU load: the sample pin's high time -------------------------------------------------- */
static avr_cycle_count_t window_start, pin_rose;
static unsigned long long pin_cycles, pin_max, pin_count;

static void sample_pin(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq, (void)param;
    if (value) {
        pin_rose = avr->cycle;
    } else if (pin_rose) {
        unsigned long long width = avr->cycle - pin_rose;
        pin_cycles += width;
        pin_count++;
        if (width > pin_max) pin_max = width;
        pin_rose = 0;
    }
}

static void report_load(void) {
    if (avr->cycle - window_start < LOAD_WINDOW_CYCLES) return;
    if (pin_count)
        printf("load %lld %lld %llu %llu %llu\n", now_us(), sim_us(), pin_count, pin_max, pin_cycles / pin_count);
    window_start = avr->cycle;
    pin_cycles = pin_max = pin_count = 0;
}

/* ---- host link: UART0 <-> pty ------------------------------------------------------------- */
static unsigned char rx[4096];
static size_t rx_len, rx_done;
static int uart_xon = 1;
static avr_cycle_count_t next_rx_cycle;
static avr_irq_t *uart0_input;

static void uart0_output(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)param;
    unsigned char byte = value & 0xFF;
    if (connected && write(master, &byte, 1) < 0 && errno != EAGAIN) connected = 0;
    /* unconnected or full: the byte is lost, as on a USB serial port nobody reads */
}

static void uart0_xon(struct avr_irq_t *irq, uint32_t value, void *param) { (void)irq, (void)value, (void)param, uart_xon = 1; }
static void uart0_xoff(struct avr_irq_t *irq, uint32_t value, void *param) { (void)irq, (void)value, (void)param, uart_xon = 0; }

static void reset_board(void) {
    avr_reset(avr);
    int bauded[3];
    for (int b = 0; b < 3; b++) bauded[b] = buses[b].bauded;
    memset(buses, 0, sizeof buses);  /* not the drivers: they keep power and their bauding */
    for (int b = 0; b < 3; b++) buses[b].bauded = bauded[b];
    hold_estop_pin(!powered);
    printf("reset %lld %lld\n", now_us(), sim_us());
}

/* Hold the board in its bootloader for boot_ms, dropping what the host sends meanwhile. */
static void bootloader(int boot_ms) {
    long long until = now_us() + boot_ms * 1000LL;
    unsigned char junk[256];
    while (now_us() < until && !quitting) {
        while (read(master, junk, sizeof junk) > 0) {}
        usleep(1000);
    }
    rx_len = rx_done = 0;
    origin_us = now_us() - sim_us();
}

/* Commands on stdin: `estop 0|1`, `reset`, `clock`. */
static void poll_commands(int boot_ms) {
    static char line[64];
    static size_t used;
    char c;
    while (read(0, &c, 1) == 1) {
        if (c != '\n') {
            if (used < sizeof line - 1) line[used++] = c;
            continue;
        }
        line[used] = 0;
        used = 0;
        if (!strcmp(line, "estop 1")) press_estop(1);
        else if (!strcmp(line, "estop 0")) press_estop(0);
        else if (!strcmp(line, "clock")) printf("clock %lld %lld\n", now_us(), sim_us());
        else if (!strcmp(line, "reset")) {
            reset_board();
            bootloader(boot_ms);
        }
    }
}

static void poll_host(int boot_ms) {
    struct pollfd p = {master, POLLIN, 0};
    poll(&p, 1, 0);
    int up = !(p.revents & POLLHUP);
    if (up != connected) {
        connected = up;
        printf("%s %lld %lld\n", up ? "connect" : "disconnect", now_us(), sim_us());
        if (up) {  /* DTR rises when the port opens, and the Arduino resets */
            reset_board();
            bootloader(boot_ms);
            return;
        }
    }
    if (connected && rx_done == rx_len && (p.revents & POLLIN)) {
        ssize_t n = read(master, rx, sizeof rx);
        rx_len = n > 0 ? (size_t)n : 0;
        rx_done = 0;
    }
    if (rx_done < rx_len && uart_xon && avr->cycle >= next_rx_cycle) {
        avr_raise_irq(uart0_input, rx[rx_done++]);
        next_rx_cycle = avr->cycle + HOST_BYTE_CYCLES;
    }
}

/* ---- pacing --------------------------------------------------------------------------------- */
/* Simulated time never runs ahead of wall time, and never races to catch up after falling
 * behind (as after the firmware's start-up arithmetic): a burst faster than real time would
 * squeeze the host's 50 ms heartbeats into more than the firmware's deadline. A lag is
 * absorbed instead, as if the board's clock had paused, and reported. */
static void pace(void) {
    long long ahead = origin_us + sim_us() - now_us();
    if (ahead > 500) {
        usleep(ahead);
    } else if (ahead < -2000) {
        origin_us -= ahead;
        printf("lag %lld %lld %lld\n", now_us(), sim_us(), -ahead / 1000);
    }
}

/* simavr's messages go to stderr, keeping stdout to events; LOG_WARNING and worse only. */
static void log_to_stderr(avr_t *a, const int level, const char *format, va_list ap) {
    (void)a;
    if (level <= LOG_WARNING) vfprintf(stderr, format, ap);
}

static void on_signal(int sig) { (void)sig, quitting = 1; }

int main(int argc, char **argv) {
    const char *firmware = NULL, *link = NULL;
    int boot_ms = 500;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--link") && i + 1 < argc) link = argv[++i];
        else if (!strcmp(argv[i], "--boot-ms") && i + 1 < argc) boot_ms = atoi(argv[++i]);
        else firmware = argv[i];
    }
    if (!firmware) {
        fprintf(stderr, "usage: %s FIRMWARE.elf [--link PATH] [--boot-ms N]\n", argv[0]);
        return 2;
    }
    setvbuf(stdout, NULL, _IOLBF, 0);
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    signal(SIGPIPE, SIG_IGN);

    avr_global_logger_set(log_to_stderr);
    elf_firmware_t f;
    memset(&f, 0, sizeof f);
    if (elf_read_firmware(firmware, &f)) {
        fprintf(stderr, "cannot read %s\n", firmware);
        return 1;
    }
    avr = avr_make_mcu_by_name("atmega2560");
    if (!avr) return 1;
    avr_init(avr);
    avr->frequency = FREQUENCY;
    avr->log = 0;
    avr_load_firmware(avr, &f);
    estop_pin = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('E'), 4);
    hold_estop_pin(0);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 7), sample_pin, NULL);
    fcntl(0, F_SETFL, fcntl(0, F_GETFL) | O_NONBLOCK);

    int slave;
    char name[128];
    if (openpty(&master, &slave, name, NULL, NULL) < 0) {
        perror("openpty");
        return 1;
    }
    struct termios tio;
    tcgetattr(slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
    close(slave);  /* so that the host's open and close show on the master as POLLHUP changes */
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
    if (link) {
        unlink(link);
        if (symlink(name, link)) {
            perror("symlink");
            return 1;
        }
    }
    printf("pty %s\n", name);

    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~AVR_UART_FLAG_STDIO;
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    uart0_input = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), uart0_output, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), uart0_xon, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), uart0_xoff, NULL);
    for (long b = 0; b < 3; b++) {
        char uart = '1' + b;
        avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS(uart), &flags);
        flags &= ~AVR_UART_FLAG_STDIO;
        avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS(uart), &flags);
        avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ(uart), UART_IRQ_OUTPUT), syren_byte, (void *)b);
    }

    origin_us = now_us();
    avr_cycle_count_t next_poll = 0;
    while (!quitting) {
        int s = avr_run(avr);
        if (s == cpu_Done || s == cpu_Crashed) {
            fprintf(stderr, "the firmware stopped (state %d)\n", s);
            break;
        }
        if (avr->cycle >= next_poll) {
            next_poll = avr->cycle + POLL_CYCLES;
            poll_host(boot_ms);
            poll_commands(boot_ms);
            report_load();
            pace();
        }
    }
    if (link) unlink(link);
    return 0;
}
