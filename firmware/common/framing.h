/* The framing both firmwares speak on their host link, shared word for word with
 * gaitctl/rigs/framing.py (FLAG, ESC, STOP, MAX_PAYLOAD) and with the reset-cause bits of each
 * board's driver (tests/test_coil_rig.py and tests/test_valve_rig.py compare them).
 *
 * A frame is FLAG, then seq, type, payload, CRC-16/XMODEM (big-endian) over seq..payload, all
 * byte-stuffed (ESC, byte ^ 0x20) so that FLAG, ESC and STOP never occur inside, then FLAG.
 * Each firmware's protocol.h gives its message types and what their payloads hold. */
#ifndef FRAMING_H
#define FRAMING_H

#define FLAG 0x7E
#define ESC 0x7D
#define STOP 0x18
#define MAX_PAYLOAD 32

/* reset cause in the banner: MCUSR's bits, or UNKNOWN when the bootloader cleared them; WATCHDOG
 * whenever the watchdog's interrupt ran before the reset, whatever the bootloader did */
#define RESET_CAUSE_UNKNOWN 0x80
#define RESET_CAUSE_WATCHDOG 0x40

#endif
