"""The coil controller firmware running in simavr (firmware/coil_controller/sim/harness.c), for
hardware-in-the-loop tests: a pty the host opens like /dev/ttyACM0, and the emulated SyRen25
drivers' outputs as they change, stamped with time.monotonic() and with the board's own
simulated clock (which pauses when a loaded machine cannot keep the simulation in real time)."""

from __future__ import annotations

import os
import shutil
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import helpers

ROOT = Path(__file__).resolve().parents[1]
FIRMWARE = ROOT / "firmware" / "coil_controller"
RIG = ROOT / "hardware_profiles" / "millirobot_rig.yaml"

# A host process that plays a long gait, to be killed: python -c HOST PROFILE
HOST = """
import sys
from gaitctl.systems.millirobot.coil import CoilController, Gait
from gaitctl.core.profiles import load_profile
from gaitctl.systems.millirobot.profile import CoilProfile
controller = CoilController(load_profile(sys.argv[1], CoilProfile))
controller.open()
print("playing", flush=True)
controller.play(Gait(12.0, 2.0, 30.0, 60.0, 1000))
"""


REPLY_TIMEOUT_S = 2.0


def rig_profile_text(port: str) -> str:
    """The shipped rig profile on `port`. The board is a simulation on a shared machine, which
    may stall it for a while: the reply timeout allows for that generously (0.1 s on the real
    board); the firmware's deadline cannot be stretched by it."""
    return RIG.read_text().replace("port: /dev/ttyACM0", f"port: {port}").replace(
        "read_timeout_s: 0.1", f"read_timeout_s: {REPLY_TIMEOUT_S}")


def toolchain_missing() -> str | None:
    """Why the firmware cannot be built and simulated here, or None."""
    if not shutil.which("avr-gcc"):
        return "avr-gcc is not installed (Debian: gcc-avr avr-libc)"
    if not Path("/usr/include/simavr/sim_avr.h").exists():
        return "simavr's headers are not installed (Debian: simavr libsimavr-dev libelf-dev)"
    return None


def build(out: Path) -> tuple[Path, Path]:
    """Build firmware and harness into `out`; skip (or fail where CI demands them) without the toolchain."""
    _require_toolchain()
    # no bootloader in simavr: the firmware reads the reset cause itself
    subprocess.run(["make", "-s", "-C", str(FIRMWARE), f"BUILD={out}", "BOOTLOADER=none", "all", "harness"],
                   check=True, capture_output=True)
    return out / "coil_controller.elf", out / "coil_harness"


def build_with_test_hooks(out: Path, bootloader: str) -> Path:
    """The firmware with its simulation-only hooks (a frame that hangs it), built for `bootloader`:
    `stk500v2` ignores MCUSR as on a stock Mega, `none` reads it."""
    _require_toolchain()
    subprocess.run(["make", "-s", "-C", str(FIRMWARE), f"BUILD={out}", f"BOOTLOADER={bootloader}", "TEST_HOOKS=1",
                    "all"], check=True, capture_output=True)
    return out / "coil_controller.elf"


def _require_toolchain() -> None:
    missing = toolchain_missing()
    if missing:
        helpers.unavailable(missing)


@dataclass(frozen=True)
class Output:
    t: float    # wall time, time.monotonic()
    sim: float  # the board's time, s
    coil: int
    value: int


@dataclass(frozen=True)
class Event:
    word: str
    t: float
    sim: float
    rest: list[str]


class CoilBoard:
    """One simulated board: start it, open `port`, read `outputs` and `events`."""

    def __init__(self, elf: Path, harness: Path, port: Path, boot_ms: int = 300):
        self.port = str(port)
        # Niced: on a loaded machine the simulation, not the host, waits for the CPU. Its stalls
        # pause the board's clock (absorbed lag); a host stalled past the firmware's deadline
        # would trip it, as it would on the rig.
        self.process = subprocess.Popen([str(harness), str(elf), "--link", self.port, "--boot-ms", str(boot_ms)],
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        text=True, preexec_fn=lambda: os.nice(10))
        self.outputs: list[Output] = []
        self.events: list[Event] = []
        self._ready = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()
        if not self._ready.wait(10):
            raise RuntimeError("the coil harness did not start")

    def _read(self) -> None:
        for line in self.process.stdout:
            word, *rest = line.split()
            if word == "pty":
                self._ready.set()
            elif word == "out":
                self.outputs.append(Output(int(rest[0]) / 1e6, int(rest[1]) / 1e6, int(rest[2]), int(rest[3])))
            else:
                self.events.append(Event(word, int(rest[0]) / 1e6, int(rest[1]) / 1e6, rest[2:]))

    def values_at(self, t: float) -> list[int]:
        """Every driver's output at monotonic time t."""
        values = [0] * 6
        for out in self.outputs:
            if out.t > t:
                break
            values[out.coil] = out.value
        return values

    def last_nonzero(self) -> Output | None:
        """The last change of a driver to a non-zero output."""
        return next((o for o in reversed(self.outputs) if o.value != 0), None)

    def zeroed(self) -> Output | None:
        """The change that left every driver at zero for good: the last change of all, when every
        output is zero now; None while one is still driven (or none ever was)."""
        outputs = list(self.outputs)
        if not outputs or any(self.values_at(float("inf"))):
            return None
        return outputs[-1]

    def command(self, line: str) -> None:
        """`estop 1`, `estop 0`, `reset` or `clock` (see the harness)."""
        self.process.stdin.write(line + "\n")
        self.process.stdin.flush()

    def clock(self) -> float:
        """The board's time now (s), read through the harness's own output: when it returns,
        every line the harness printed before (each output and event so far) has been read.
        Waits for the harness however slow a loaded machine makes it, not for a time."""
        asked = sum(1 for e in self.events if e.word == "clock")
        self.command("clock")
        while True:
            clocks = [e for e in self.events if e.word == "clock"]
            if len(clocks) > asked:
                return clocks[asked].sim
            if self.process.poll() is not None:
                raise RuntimeError(f"the coil harness ended: {self.process.stderr.read()}")
            time.sleep(0.005)

    def loads(self) -> list[tuple[int, int, int]]:
        """(samples, longest and mean sample in CPU cycles) of each 0.25 s of board time that played."""
        return [tuple(int(v) for v in e.rest) for e in self.events if e.word == "load"]

    def lag_between(self, start: float, end: float) -> float:
        """Seconds of wall time the simulation lost (and absorbed) between two wall times."""
        return sum(int(e.rest[0]) / 1000 for e in self.events if e.word == "lag" and start <= e.t <= end)

    def all_zero(self, timeout: float = 5.0) -> bool:
        """Whether every driver's latest output is zero, waiting for the board's output lines to
        be read: they are timestamped as they are read, so on a loaded machine the line of a
        change the firmware made before the host heard of it can still be in the pipe."""
        return self.wait_for(lambda: not any(self.values_at(float("inf"))), timeout)

    def wait_for(self, predicate, timeout: float = 5.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(0.01)
        return False

    def until(self, predicate, board_s: float) -> bool:
        """Whether predicate() comes true within `board_s` of the board's own time. A loaded
        machine slows the simulation (down to a few percent of real time) and so the firmware's
        own delays, and this wait with them; each check follows a clock read, so it sees every
        line the harness printed before."""
        start = self.clock()
        while True:
            now = self.clock()
            if predicate():
                return True
            if now - start > board_s:
                return False

    def stop(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(5)
        except subprocess.TimeoutExpired:
            self.process.kill()
