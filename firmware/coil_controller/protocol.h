/* The host link, shared word for word with gaitctl/systems/millirobot/coil.py (a test compares them).
 *
 * Framed as firmware/common/framing.h says, and as the valve controller's: FLAG, then seq, type,
 * payload, CRC-16/XMODEM (big-endian) over seq..payload, all byte-stuffed (ESC, byte ^ 0x20) so
 * that FLAG, ESC and STOP never occur inside, then FLAG. Multi-byte fields are big-endian. A reply carries the seq of its request; frames the
 * firmware sends on its own (boot banner, faults) carry seq 0. STOP, anywhere in the
 * stream and outside any frame, zeroes every output at once and latches: nothing drives
 * again until ARM, and frames that arrived before the STOP are never acted on. */
#ifndef COIL_PROTOCOL_H
#define COIL_PROTOCOL_H

#define PROTOCOL_VERSION 2

#include "framing.h"  /* FLAG, ESC, STOP, MAX_PAYLOAD, RESET_CAUSE_* (firmware/common/) */

/* host -> firmware */
#define MSG_QUERY 'Q'         /* -> BANNER */
#define MSG_CALIBRATE 'C'     /* 6 x (int16 y, int16 z): coil current per field, 0.1 mA per mT;
                                 u16 continuous mA, u16 heat budget A^2 s (each at most the compiled-in one) -> ACK */
#define MSG_ARM 'R'           /* leave the latched stop (after boot, STOP, e-stop or overheating) -> ACK */
#define MSG_GAIT 'G'          /* u16 B_max uT, u16 f mHz, i16 alpha1 cdeg, i16 alpha2 cdeg, u16 periods -> ACK */
#define MSG_DRIVE 'D'         /* u8 coil, i16 mA, u16 ms: one coil alone at a steady current (calibration) -> ACK */
#define MSG_HEARTBEAT 'H'     /* -> TELEMETRY */
#define MSG_ZERO 'Z'          /* outputs to zero, stop playing -> ACK */

/* firmware -> host */
#define MSG_BANNER 'B'        /* u8 protocol, u8 major, u8 minor, u8 coils, u8 first address, u16 sample rate,
                                 u16 coil limit mA, u16 full scale mA, u16 field limit uT, u16 max f mHz,
                                 u16 deadline ms, u16 continuous mA, u16 heat budget A^2 s, u8 reset cause */
#define MSG_ACK 'A'           /* u8 request type, u8 flags */
#define MSG_TELEMETRY 'T'     /* u8 state, u8 flags, u32 samples, u16 periods, u16 rejected frames,
                                 u16 peak requested mA, 6 x i8 duty, u8 hottest coil's heat in % of the budget */
#define MSG_FAULT 'F'         /* u8 state: the firmware zeroed the outputs on its own */
#define MSG_ERROR 'E'         /* u8 request type (0 if unreadable), u8 error */

/* states */
#define STATE_IDLE 0
#define STATE_PLAYING 1
#define STATE_DONE 2          /* played the periods asked for */
#define STATE_TRIPPED 3       /* the host fell silent */
#define STATE_STOPPED 4       /* STOP byte, or just booted: latched until ARM */
#define STATE_ESTOP 5         /* the e-stop input: latched until released, the drivers re-bauded, and ARM */
#define STATE_HOT 6           /* a coil used up its heat budget: latched until it cooled to half, and ARM */

/* flags: what was clamped to the compiled-in limits since the last GAIT */
#define FLAG_FIELD_CLAMPED 0x01
#define FLAG_FREQUENCY_CLAMPED 0x02
#define FLAG_CURRENT_CLAMPED 0x04
#define FLAG_RX_OVERFLOW 0x08

/* errors */
#define ERR_CRC 1
#define ERR_LENGTH 2
#define ERR_TYPE 3
#define ERR_NOT_CALIBRATED 4
#define ERR_VALUE 5
#define ERR_STOPPED 6         /* latched: ARM first (or a STOP came after this frame) */
#define ERR_ESTOP 7           /* the e-stop is pressed, or the drivers are still powering up after it */
#define ERR_HOT 8             /* a coil is still above half its heat budget */

#endif
