"""The framing both firmwares speak on their serial link (firmware/common/framing.h, shared by
firmware/coil_controller/ and firmware/valve_controller/): sequence number, type, payload and a CRC-16/XMODEM
(`binascii.crc_hqx`, the same CRC as avr-libc's `_crc_xmodem_update`), byte-stuffed between
FLAG bytes. STOP is never inside a frame, so a board can act on it before any parsing.

Written here rather than taken from a library: the format is the firmwares' own (HDLC-like
stuffing that also escapes STOP), and the few lines of it must match the C side byte for byte."""

from __future__ import annotations

import binascii
from dataclasses import dataclass

FLAG, ESC, STOP = 0x7E, 0x7D, 0x18
MAX_PAYLOAD = 32
# the banners' reset cause: MCUSR's bits, or UNKNOWN when a bootloader cleared them; WATCHDOG
# whenever the watchdog's interrupt ran before the reset, whatever the bootloader did
RESET_CAUSE_UNKNOWN = 0x80
RESET_CAUSE_WATCHDOG = 0x40


def encode(seq: int, kind: int, payload: bytes = b"") -> bytes:
    """One frame on the wire."""
    body = bytes([seq, kind]) + payload
    body += binascii.crc_hqx(body, 0).to_bytes(2, "big")
    out = bytearray([FLAG])
    for byte in body:
        out += bytes([ESC, byte ^ 0x20]) if byte in (FLAG, ESC, STOP) else bytes([byte])
    out.append(FLAG)
    return bytes(out)


@dataclass(frozen=True)
class Frame:
    seq: int
    kind: int
    payload: bytes


class Deframer:
    """Splits received bytes into frames; one with a bad CRC or length is counted and dropped."""

    def __init__(self) -> None:
        self.buffer = bytearray()
        self.escaped = False
        self.rejected = 0

    def feed(self, data: bytes) -> list[Frame]:
        frames = []
        for byte in data:
            if byte == FLAG:
                if self.buffer:
                    frame = self._close()
                    if frame:
                        frames.append(frame)
                self.buffer.clear()
                self.escaped = False
            elif byte == ESC:
                self.escaped = True
            elif len(self.buffer) <= MAX_PAYLOAD + 4:  # past it the frame is bad already: stop growing
                self.buffer.append(byte ^ 0x20 if self.escaped else byte)
                self.escaped = False
        return frames

    def _close(self) -> Frame | None:
        body = bytes(self.buffer)
        if not 4 <= len(body) <= MAX_PAYLOAD + 4 or binascii.crc_hqx(body[:-2], 0) != int.from_bytes(body[-2:], "big"):
            self.rejected += 1
            return None
        return Frame(body[0], body[1], body[2:-2])
