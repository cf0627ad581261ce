"""The serial link the drivers share: its `broken` flag and `reconnect`, which the robots call after a link fault."""

import termios

import serial

from gaitctl.core.errors import GaitctlError, RobotLost

# What a serial port raises when its adapter is unplugged mid-run: pyserial's own errors, the
# OS's, and termios' (from flushing a port whose device has gone).
LINK_ERRORS = (OSError, serial.SerialException, termios.error)


class Link:
    """A driver's link to its rig. A link fault sets `broken`: the device is in a state we do not
    know, so the robot calls `reconnect` before the next trial."""

    device = "rig"
    broken = False

    @property
    def where(self) -> str:
        """The port or address the messages name; a driver without a profile says its own."""
        return self.profile.port

    def reconnect(self) -> None:
        """Close and open again (which resets what opening resets), or GaitctlError: gone."""
        self.close()
        self.broken = False
        try:
            self.open()
        except RobotLost:
            raise  # it answered, and what it said is the operator's to mend (a servo outside its range)
        except GaitctlError as exc:
            raise GaitctlError(f"the {self.device} at {self.where} is gone: {exc}") from None


class SerialLink(Link):
    """A driver holding one pyserial port, `link`, opened on the device `port` names."""

    port: str
    link = None

    @property
    def where(self) -> str:
        return self.port

    def close(self) -> None:
        if self.link is not None:
            try:
                self.link.close()
            except LINK_ERRORS:
                pass  # a port that went away is closed enough
            self.link = None
