/* Compiled-in facts and hard limits of one soft-arm valve board. Nothing the host sends can
 * exceed these: change them here and reflash, then state the same numbers in the rig's
 * hardware profile (the host refuses a board whose MAX_KPA differs from its own). */
#ifndef VALVE_CONFIG_H
#define VALVE_CONFIG_H

#define FIRMWARE_MAJOR 1
#define FIRMWARE_MINOR 0

#define CHAMBERS 6
#define HOST_BAUD 115200UL          /* USART0, the board's USB serial port */
#define HOST_DEADLINE_MS 100        /* every chamber vents when the host is silent this long (it sends every 10 ms) */
#define WATCHDOG_TIMEOUT WDTO_60MS   /* ~64 ms to the watchdog's interrupt (vent), as long again to the reset */
#define SAMPLE_RATE_HZ 500          /* sensor scan and valve decision per second (Timer1) */

#define MAX_KPA 90                  /* the highest setpoint: every setpoint is clamped to it */
#define OVER_PRESSURE_KPA 100       /* any chamber measured above it vents every chamber, latched */
#define HYSTERESIS_DKPA 10          /* bang-bang band around the setpoint, 0.1 kPa units (1.0 kPa) */

/* Valve timing: a valve that closed stays closed this long before it may open again (a solenoid
 * switches in about 4 ms; chattering faster only heats it). Closing is never delayed. */
#define VALVE_MIN_OFF_MS 4

/* MPX5100GP-class gauge sensor on a 5 V supply and the ADC's 5 V AVCC reference:
 * 0.2 V at 0 kPa, 4.7 V at 100 kPa (45 mV per kPa); 10-bit counts of 4.883 mV. */
#define SENSOR_ZERO_COUNTS 41       /* 0.2 V */
#define SENSOR_DKPA_PER_COUNT_Q10 1111  /* 0.1 kPa per count, x1024: 4.883 mV / 4.5 mV per 0.1 kPa */
#define SENSOR_MIN_COUNTS 20        /* below 0.1 V: the sensor is disconnected (its input's pull-down reads 0 V) */
#define SENSOR_MAX_COUNTS 1004      /* above 4.9 V: shorted to the supply */

#if MAX_KPA >= OVER_PRESSURE_KPA
#error "MAX_KPA must be below OVER_PRESSURE_KPA"
#endif
#if OVER_PRESSURE_KPA > 100
#error "the sensor reads at most 100 kPa: OVER_PRESSURE_KPA above it would never trip"
#endif
#if HOST_DEADLINE_MS > 200
#error "the host-silence deadline must be 200 ms or less"
#endif

#endif
