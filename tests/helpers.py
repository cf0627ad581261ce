"""Function robots for the tests: one per learning shape, plus faulty and slow ones; and the
recipes' scripts as modules."""

from __future__ import annotations

import importlib.util
import math
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

from gaitctl.core.errors import RobotFault

# .ci/run sets it: there every test must run, so a missing toolchain, browser or extra fails
REQUIRE_ALL = bool(os.environ.get("GAITCTL_REQUIRE_HIL"))


def unavailable(reason: str):
    """Skip a test that cannot run here for `reason`; fail it where every test must run (CI)."""
    import pytest

    if REQUIRE_ALL:
        pytest.fail(f"every test must run here (GAITCTL_REQUIRE_HIL), but {reason}")
    pytest.skip(reason)


def recipe_script(system: str, name: str):
    """recipes/SYSTEM/NAME.py imported as the module NAME (registered, as dataclasses look their
    module up), without running its main."""
    path = Path(__file__).resolve().parent.parent / "recipes" / system / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def needs(module: str, extra: str):
    """`module` imported, or the test skipped (failed in CI) naming the extra that installs it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        unavailable(f"{module} is not installed (pip install -e '.[{extra}]')")


def bump(params):
    return math.exp(-sum((float(v) - 0.6) ** 2 for v in params.values()) / 0.08)


def slow_bump(params):
    time.sleep(0.004)
    return bump(params)


def noisy(params, rng):
    return bump(params) + rng.normal(0, 0.05)


def faulty_on_high_x(params):
    """Faults whenever x > 0.8: such trials end abandoned after their retries."""
    if params["x"] > 0.8:
        raise RobotFault("robot fell over")
    return bump(params)


class FlakyOnce:
    """Every trial's first attempt faults; the retry succeeds."""

    def __init__(self):
        self.calls = 0

    def __call__(self, params):
        self.calls += 1
        if self.calls % 2 == 1:
            raise RobotFault("link dropped")
        return bump(params)


class Walker:
    """Online per-step shape: the state persists between trials; a fall resets it (an event)."""

    def __init__(self):
        self.x = 0.0
        self.steps = 0

    def __call__(self, params):
        self.steps += 1
        self.x = 0.9 * self.x + params["gain"] - 0.5
        events = []
        if abs(self.x) > 1.0 or self.steps % 10 == 0:
            reason = "halted" if abs(self.x) > 1.0 else "every 10 steps"
            events.append({"event": "reset", "reason": reason})
            self.x = 0.0
        return {"score": -abs(self.x), "observations": {"state": self.x}, "events": events}


def recorder(params, rng):
    """Model-based shape: each trial carries a time-series recording as an artifact."""
    t = np.linspace(0, 1, 200)
    trace = np.sin(2 * np.pi * 3 * t * params["x"]) + rng.normal(0, 0.01, t.size)
    return {"score": float(-np.var(trace)), "artifacts": {"pressure": trace}, "observations": {"samples": t.size}}


def records_pid(params):
    Path(os.environ["GAITCTL_TEST_PIDFILE"]).write_text(str(os.getpid()))
    time.sleep(0.005)
    return bump(params)


class SafeStateProbe:
    """Appends a line to $GAITCTL_TEST_PROBE for every safe_state and close; can misbehave."""

    def __init__(self):
        self.path = Path(os.environ["GAITCTL_TEST_PROBE"])
        self.mode = os.environ.get("GAITCTL_TEST_MODE", "")
        self.calls = 0

    def _note(self, what):
        with open(self.path, "a") as fh:
            fh.write(what + "\n")

    def __call__(self, params):
        self.calls += 1
        self._note("execute")
        if self.mode == "crash" and self.calls == 3:
            raise ZeroDivisionError("simulator blew up")
        if self.mode == "slow":
            time.sleep(0.05)
        return bump(params)

    def safe_state(self):
        self._note("safe_state")

    def close(self):
        self._note("close")


class CentreSearch:
    """A plugin optimiser: random search that always proposes the space's centre first."""

    from gaitctl.core.optimiser import Optimiser as _Base

    class Impl(_Base):
        def ask(self, rng):
            if not self.history:
                return self.space.decode([0.5] * len(self.space.free))
            return self.space.sample(rng)


def millirobot_like(params):
    """A smooth stand-in for stride over (B_max, f, alpha1, alpha2), peaking at (11, 8, 25, 65)."""
    return 3.0 * math.exp(-((params["B_max"] - 11) / 3) ** 2 - ((params["f"] - 8) / 6) ** 2
                          - ((params["alpha1"] - 25) / 15) ** 2 - ((params["alpha2"] - 65) / 15) ** 2)


def explodes(params):
    raise ZeroDivisionError("simulator diverged")


def sleepy(params):
    time.sleep(float(os.environ.get("GAITCTL_TEST_SLEEP", "0.2")))
    return bump(params)


def log_bytes(folder):
    """A measure of a run's (or a queue's) progress: the bytes of every log.jsonl under `folder`."""
    return sum(p.stat().st_size for p in Path(folder).rglob("log.jsonl"))


def kill_repeatedly(command, env, kills, folder, seed, most=4000):
    """Start `command` and SIGKILL it once its logs under `folder` have grown by a random
    1..`most` bytes, `kills` times (fewer if it finishes first); returns how many times it was
    killed. Kills are timed by what the process wrote, not by the clock, so a loaded machine
    (a slow start-up) moves them no nearer the start."""
    import random
    import signal
    import subprocess

    chooser = random.Random(seed)
    done = 0
    while done < kills:
        target = log_bytes(folder) + chooser.randint(1, most)
        process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        while process.poll() is None and log_bytes(folder) < target:
            time.sleep(0.001)
        if process.poll() is None:
            process.send_signal(signal.SIGKILL)
            process.wait()
            done += 1
            continue
        if process.returncode != 0:
            raise AssertionError(process.stderr.read().decode())
        break
    return done


class LosesSight:
    """The third execution finds the robot out of view, once: the file $GAITCTL_TEST_LOST
    remembers it (across resumes) and notes every safe_state from then on."""

    def __init__(self):
        self.marker = Path(os.environ["GAITCTL_TEST_LOST"])
        self.calls = 0

    def __call__(self, params):
        from gaitctl.core.errors import RobotLost

        self.calls += 1
        if self.calls == 3 and not self.marker.exists():
            self.marker.write_text("lost\n")
            raise RobotLost("the camera lost the robot: seen in 0 frames")
        return bump(params)

    def safe_state(self):
        if self.marker.exists():
            with open(self.marker, "a") as fh:
                fh.write("parked\n")


GATE = threading.Semaphore(0)


def gated_bump(params):
    """Waits for the test to let each trial through (GATE.release()), at most 60 s."""
    if not GATE.acquire(timeout=60):
        raise RobotFault("the test never let this trial through")
    return bump(params)


def gate_file_bump(params):
    """Waits for the test to create the file $GAITCTL_TEST_GATE (at most 60 s): a run in another
    process that lasts until the test lets it end."""
    gate, deadline = Path(os.environ["GAITCTL_TEST_GATE"]), time.monotonic() + 60
    while not gate.exists():
        if time.monotonic() > deadline:
            raise RobotFault("the test never opened the gate")
        time.sleep(0.01)
    return bump(params)


class Scripted:
    """Scores read from a table: the run with seed s scores table[s][i] on its trial i, whatever
    the parameters, so a report of its runs has best-so-far values known in advance."""

    def __init__(self, seed, table):
        self.scores = iter(table[seed])

    def __call__(self, params):
        return next(self.scores)


def notes_params(params):
    """Appends the parameters it measures, one JSON line each, to $GAITCTL_TEST_EXECUTIONS."""
    import json

    with open(os.environ["GAITCTL_TEST_EXECUTIONS"], "a") as fh:
        fh.write(json.dumps(params) + "\n")
    return bump(params)


def notes_pid(params):
    """Appends the pid of the process measuring the trial to $GAITCTL_TEST_PIDS."""
    with open(os.environ["GAITCTL_TEST_PIDS"], "a") as fh:
        fh.write(f"{os.getpid()}\n")
    return bump(params)


def sigterm_once(params):
    """Sends its own process SIGTERM at the first trial (the file GAITCTL_TEST_SIGTERM says it did)."""
    import signal

    marker = Path(os.environ["GAITCTL_TEST_SIGTERM"])
    if not marker.exists():
        marker.write_text("sent\n")
        os.kill(os.getpid(), signal.SIGTERM)
    return bump(params)


def dies(params):
    """The process running the trial dies at once, as one the kernel killed for memory."""
    os._exit(9)


def unchecked_rig():
    """A real rig's profile kind that brings no rig check of its own (a plugin's oversight)."""
    from typing import Literal

    from gaitctl.core.profiles import SerialRig

    class UncheckedRig(SerialRig):
        kind: Literal["unchecked"]
    return UncheckedRig


UncheckedRig = unchecked_rig()


def three_matter(params):
    """Of any number of parameters, only x07, x23 and x41 move the score."""
    return params["x07"] + params["x23"] + params["x41"]


class WebhookReceiver:
    """A local webhook that apprise's json:// posts to: each notification's title and body."""

    def __init__(self):
        import http.server
        import json

        received = self.received = []

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_POST(self):
                received.append(json.loads(self.rfile.read(int(self.headers["Content-Length"]))))
                self.send_response(200)
                self.end_headers()

            def log_message(self, *args):
                pass

        self.server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"json://127.0.0.1:{self.server.server_address[1]}/hook"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()


# The soft arm rig tests' emulated markers stream from the test process beside the simulation:
# on a loaded machine a stream went silent for 1.1 s beside two CPU hogs and for 2.06 s beside a
# suite's worth of other work, so they count a marker as lost after 5 s (0.5 s by default;
# tests/test_mocap_system.py holds the loss itself).
LOADED_MARKER_AGE_S = 5.0
