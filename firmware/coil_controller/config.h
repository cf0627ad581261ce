/* Compiled-in facts and hard limits of one coil rig. Nothing the host sends can exceed
 * these: change them here and reflash, then state the same numbers in the rig's hardware
 * profile (`gaitctl rig check` compares the two). */
#ifndef COIL_CONFIG_H
#define COIL_CONFIG_H

#define FIRMWARE_MAJOR 2
#define FIRMWARE_MINOR 1

#define COILS 6
#define SYREN_FIRST_ADDRESS 128     /* coil k answers to address 128 + k (DIP switches) */
#define SYREN_BAUD 38400UL          /* packetized serial's fastest; buses are USART1-3, one coil pair each */
#define SYREN_POWER_UP_MS 2000      /* drivers take up to a second to start; wait before the bauding byte */

#define HOST_BAUD 115200UL          /* USART0, the Arduino's USB serial port */
#define HOST_DEADLINE_MS 200        /* outputs go to zero when the host is silent this long */
#define WATCHDOG_TIMEOUT WDTO_120MS  /* ~128 ms to the watchdog's interrupt (zero duties), as long again to the reset */

#define SAMPLE_RATE_HZ 1200         /* waveform samples per second (Timer1) */
#define COIL_FULL_SCALE_MA 12000    /* coil current at full duty: supply voltage / coil resistance */
#define COIL_LIMIT_MA 6000          /* largest current any coil may carry */
#define FIELD_LIMIT_UT 15000        /* largest field magnitude that may be asked for (15 mT) */
#define MAX_FREQUENCY_MHZ 40000     /* 40 Hz: at least 30 samples per gait period */
#define MAX_DRIVE_MS 10000          /* longest single-coil drive (calibration) */

/* Coil heating: a coil may carry COIL_CONTINUOUS_MA for ever; above it, the excess I^2 t
 * (A^2 s) may add up to COIL_HEAT_A2S before the firmware zeroes every coil. The profile
 * may ask for less of either, never more. */
#define COIL_CONTINUOUS_MA 3000
#define COIL_HEAT_A2S 300

/* E-stop input: Mega digital pin 2 (PE4), wired through the e-stop's normally closed
 * contact to GND, internal pull-up on. Pressed (or a broken wire) reads high. */
#define ESTOP_RELEASE_MS 50         /* released only after reading low this long (contact bounce) */

#if FIELD_LIMIT_UT > 30000
#error "FIELD_LIMIT_UT above 30 mT overflows the 32-bit current arithmetic"
#endif
#if COIL_LIMIT_MA > COIL_FULL_SCALE_MA
#error "COIL_LIMIT_MA cannot exceed what full duty drives"
#endif
#if COIL_CONTINUOUS_MA > COIL_LIMIT_MA
#error "COIL_CONTINUOUS_MA cannot exceed COIL_LIMIT_MA"
#endif
#if HOST_DEADLINE_MS > 250
#error "the host-silence deadline must be 250 ms or less"
#endif

#endif
