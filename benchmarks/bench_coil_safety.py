"""How fast the coil firmware makes the coils safe, measured on the emulated SyRen25 bytes of
the real firmware in simavr, on the board's own (simulated) clock and on the wall clock:
  - the host killed mid-gait -> every output zero for good (the host-silence deadline, 200 ms);
  - the STOP byte -> every output zero for good.
The wall clock includes what a loaded machine took from the simulation (absorbed lag).
Needs avr-gcc and simavr (see .ci/run).
    python benchmarks/bench_coil_safety.py [--rounds 20]
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from coilboard import FIRMWARE, HOST, CoilBoard, rig_profile_text  # noqa: E402

from gaitctl.core.profiles import load_profile  # noqa: E402
from gaitctl.systems.millirobot import coil  # noqa: E402
from gaitctl.systems.millirobot.coil import CoilController, Gait  # noqa: E402
from gaitctl.systems.millirobot.profile import CoilProfile


def profile_for(board: CoilBoard, folder: Path) -> Path:
    path = folder / "rig.yaml"
    path.write_text(rig_profile_text(board.port).split("tracker:")[0])
    return path


def zero_after(board: CoilBoard, event: str, t: float) -> tuple[float, float]:
    """(board seconds, wall seconds) from the event to the change that left every output at zero
    for good (the last coil's step to zero, not the last non-zero value before it)."""
    board.wait_for(lambda: time.monotonic() - t > 0.5 and board.zeroed() is not None, 5)
    zeroed = board.zeroed()
    mark = [e for e in board.events if e.word == event and e.t >= t - 0.05][0] if event else None
    return max(0.0, zeroed.sim - mark.sim) if mark else float("nan"), max(0.0, zeroed.t - t)


def killed_host(board: CoilBoard, profile: Path, chooser: random.Random) -> tuple[float, float]:
    host = subprocess.Popen([sys.executable, "-c", HOST, str(profile)], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    host.stdout.readline()
    time.sleep(chooser.uniform(0.3, 0.8))
    host.send_signal(signal.SIGKILL)
    killed = time.monotonic()
    host.wait()
    return zero_after(board, "disconnect", killed)


def stop_byte(board: CoilBoard, profile: Path, chooser: random.Random) -> tuple[float, float]:
    controller = CoilController(load_profile(profile, CoilProfile))
    controller.open()
    try:
        controller.request(coil.MSG_GAIT, Gait(12.0, 2.0, 30.0, 60.0, 1000).payload(), coil.MSG_ACK)
        until = time.monotonic() + chooser.uniform(0.2, 0.4)
        while time.monotonic() < until:
            time.sleep(controller.profile.heartbeat_s)
            controller.heartbeat()
        controller.port.write(bytes([coil.STOP]))
        stopped = time.monotonic()
        return zero_after(board, "", stopped)
    finally:
        controller.close()


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=20)
    args = parser.parse_args()
    chooser = random.Random(0)
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        subprocess.run(["make", "-s", "-C", str(FIRMWARE), f"BUILD={folder}", "BOOTLOADER=none", "all", "harness"],
                       check=True)
        for name, trial in (("host killed", killed_host), ("STOP byte", stop_byte)):
            board = CoilBoard(folder / "coil_controller.elf", folder / "coil_harness", folder / "tty")
            try:
                profile = profile_for(board, folder)
                results = [trial(board, profile, chooser) for _ in range(args.rounds)]
            finally:
                board.stop()
            for clock, times in (("board", [r[0] for r in results]), ("wall", [r[1] for r in results])):
                times = [t * 1000 for t in times if t == t]
                if times:
                    print(f"{name} -> all coils zero, {clock} clock, {len(times)} rounds: median "
                          f"{statistics.median(times):.1f} ms, min {min(times):.1f} ms, max {max(times):.1f} ms")


if __name__ == "__main__":
    main()
