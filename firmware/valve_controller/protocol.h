/* The host link, shared word for word with gaitctl/rigs/valve_board.py (a test compares them).
 *
 * Framed as firmware/common/framing.h says, and as the coil controller's: FLAG, then seq, type,
 * payload, CRC-16/XMODEM (big-endian) over seq..payload, all byte-stuffed (ESC, byte ^ 0x20) so
 * that FLAG, ESC and STOP never occur inside, then FLAG. Multi-byte fields are big-endian;
 * pressures are in 0.1 kPa. A reply carries the seq of its request; frames the firmware sends on
 * its own (boot banner, faults) carry seq 0. STOP, anywhere in the stream, vents every chamber
 * from the receive interrupt and latches: nothing fills again until ARM, and frames that arrived
 * before the STOP are never acted on. A frame with a bad CRC is answered with ERROR and never
 * acted on. */
#ifndef VALVE_PROTOCOL_H
#define VALVE_PROTOCOL_H

#define PROTOCOL_VERSION 1

#include "framing.h"  /* FLAG, ESC, STOP, MAX_PAYLOAD, RESET_CAUSE_* (firmware/common/) */

/* host -> firmware */
#define MSG_QUERY 'Q'         /* -> BANNER */
#define MSG_ARM 'R'           /* leave the latched vent -> ACK, or ERROR while a cause remains */
#define MSG_SET 'S'           /* 6 x u16 setpoint 0.1 kPa, once per 10 ms sample (the heartbeat) -> TELEMETRY */
#define MSG_READ 'H'          /* -> TELEMETRY */

/* firmware -> host */
#define MSG_BANNER 'B'        /* u8 protocol, u8 major, u8 minor, u8 chambers, u16 sample rate Hz,
                                 u16 max 0.1 kPa, u16 over-pressure 0.1 kPa, u16 deadline ms,
                                 u16 hysteresis 0.1 kPa, u8 reset cause */
#define MSG_ACK 'A'           /* u8 request type */
#define MSG_TELEMETRY 'T'     /* u8 state, u8 latch reason, u8 its chamber (0xFF: none), u8 sensor faults
                                 (bit k: chamber k), u8 fill valves open, u8 vent valves open, u32 samples,
                                 u16 setpoints clamped, u16 bad frames, 6 x i16 measured 0.1 kPa */
#define MSG_FAULT 'F'         /* u8 latch reason, u8 chamber: the firmware vented every chamber on its own */
#define MSG_ERROR 'E'         /* u8 request type (0 if unreadable), u8 error */

/* states */
#define STATE_VENTED 0        /* every fill valve closed, every vent open: latched until ARM */
#define STATE_ACTIVE 1        /* tracking the host's setpoints */

/* latch reasons */
#define REASON_NONE 0
#define REASON_BOOT 1
#define REASON_STOP 2
#define REASON_HOST_SILENT 3
#define REASON_OVER_PRESSURE 4
#define REASON_SENSOR 5       /* a reading outside the sensor's valid range: disconnected or shorted */
#define REASON_WATCHDOG 6

#define NO_CHAMBER 0xFF

/* errors */
#define ERR_CRC 1
#define ERR_LENGTH 2
#define ERR_TYPE 3
#define ERR_STOPPED 4         /* a STOP came after this ARM */
#define ERR_SENSOR 5          /* ARM refused: a sensor reads outside its valid range */
#define ERR_OVER_PRESSURE 6   /* ARM refused: a chamber is still above OVER_PRESSURE_KPA */

#endif
