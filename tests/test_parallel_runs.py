"""Simulated rigs hold no device: runs on them go side by side, and two runs that need the
same earlier run produce it once (each waits for the process producing it, then finds it complete)."""

import fcntl
import os
import select
import shutil
import signal
import subprocess
import sys
import time

import pytest
from conftest import ROOT

from gaitctl.core.errors import Aborted
from gaitctl.core.profiles import RigProfile, load_profile
from gaitctl.rigs.check import check_rig
from gaitctl.runs import lockwait
from gaitctl.runs.log import LOG_NAME, RunLock, read_log
from gaitctl.runs.riglock import rig_lock
from gaitctl.runs.signals import SignalGuard

NEEDED = ("freq-sweep/robot1", "freq-sweep/robot2", "prior-generation/robot1")


def _read_until(stream, text, deadline):
    """What `stream` (a process's pipe) says up to and including a line holding `text`; fails at
    the deadline or when the process closes it first."""
    said = b""
    while text.encode() not in said:
        ready, _, _ = select.select([stream], [], [], max(0.0, deadline - time.monotonic()))
        chunk = os.read(stream.fileno(), 4096) if ready else b""
        assert chunk, f"never said {text!r} (deadline or end); said:\n{said.decode()}"
        said += chunk
    return said.decode()


def test_two_simulated_runs_in_parallel_share_the_rig_and_their_needed_runs(tmp_path):
    for folder in ("recipes", "hardware_profiles"):
        shutil.copytree(ROOT / folder, tmp_path / folder, symlinks=True)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    needed = tmp_path / "results" / "millirobot" / NEEDED[2]
    needed.mkdir(parents=True)
    with open(needed / ".lock", "a+") as producer:  # another process is producing a run both need
        fcntl.flock(producer, fcntl.LOCK_EX)
        producer.write("4242")
        producer.flush()
        runs = [subprocess.Popen([sys.executable, "-m", "gaitctl", "run", "recipes/bo_prior.yaml", "--seed", str(seed),
                                  "--output", f"out/{seed}", "--set", "budget.trials=2", "--set", "confirm.repeats=0",
                                  "-q"], cwd=tmp_path, env=env, stderr=subprocess.PIPE)
                for seed in (1, 2)]
        try:
            deadline = time.monotonic() + 60
            waiting = f"waiting for pid 4242, which is producing results/millirobot/{NEEDED[2]}"
            said = [_read_until(run.stderr, waiting, deadline) for run in runs]  # both wait, neither produces it
            assert not (needed / LOG_NAME).exists()
        finally:
            fcntl.flock(producer, fcntl.LOCK_UN)
        errors = [said[i] + run.communicate(timeout=120)[1].decode() for i, run in enumerate(runs)]
    assert [run.returncode for run in runs] == [0, 0], errors
    for name in NEEDED:  # produced once: one header, one end, never resumed by the other
        types = [r["type"] for r in read_log(tmp_path / "results" / "millirobot" / name / LOG_NAME).records]
        assert types.count("header") == 1 and types.count("end") == 1, name
    for seed in (1, 2):
        assert [r["type"] for r in read_log(tmp_path / "out" / str(seed) / LOG_NAME).records][-1] == "end"


def test_only_real_hardware_is_exclusive(tmp_path):
    simulated = ROOT / "hardware_profiles" / "millirobot_sim.yaml"
    real = tmp_path / "rig.yaml"
    real.write_text((ROOT / "hardware_profiles" / "millirobot_rig.yaml").read_text())
    assert not load_profile(simulated).exclusive and load_profile(real).exclusive
    probe = "from gaitctl.runs.riglock import rig_lock\nimport sys\nwith rig_lock(sys.argv[1]): pass\n"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with rig_lock(simulated), rig_lock(real, holder="the bench"):
        shared = subprocess.run([sys.executable, "-c", probe, str(simulated)], env=env, capture_output=True, text=True)
        taken = subprocess.run([sys.executable, "-c", probe, str(real)], env=env, capture_output=True, text=True)
    assert shared.returncode == 0, shared.stderr
    assert "BusyError" in taken.stderr and "in use by pid" in taken.stderr and "(the bench)" in taken.stderr


def test_rig_check_opens_nothing_on_a_rig_that_is_not_exclusive(tmp_path, monkeypatch):
    """`rig check`, the rig lock and the campaign ask one question: is the rig exclusive."""
    real = tmp_path / "rig.yaml"
    real.write_text((ROOT / "hardware_profiles" / "millirobot_rig.yaml").read_text())
    monkeypatch.setattr(RigProfile, "exclusive", property(lambda self: False))
    monkeypatch.setattr(RigProfile, "rig_check", lambda self, actuate: pytest.fail("opened the rig's link"))
    _, checks = check_rig(real)
    assert [c.detail for c in checks if c.what == "link"] == ["a simulator: there is nothing to open"]


def test_waiting_for_a_run_directory_says_whom_it_waits_for_and_the_first_ctrl_c_ends_it(tmp_path, monkeypatch):
    polls = []

    def poll(seconds):  # Ctrl-C while the wait sleeps between two tries
        polls.append(seconds)
        os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(lockwait, "_sleep", poll)
    said = []
    with open(tmp_path / ".lock", "a+") as producer:  # another process producing the run
        fcntl.flock(producer, fcntl.LOCK_EX)
        producer.write("77")
        producer.flush()
        with SignalGuard(), pytest.raises(Aborted):  # as a session, whose first Ctrl-C only asks to stop
            RunLock(tmp_path, wait=True, on_wait=said.append)
    assert said == [f"waiting for pid 77, which is producing {tmp_path}"] and len(polls) == 1
