"""Simulated rigs hold no device: runs on them go side by side, and two runs that need the
same earlier run produce it once (the second waits for the first, then finds it complete)."""

import os
import shutil
import subprocess
import sys

import pytest

from gaitctl.profiles import RigProfile, load_profile
from gaitctl.rigcheck import check_rig
from gaitctl.riglock import rig_lock
from gaitctl.runlog import LOG_NAME, read_log

from conftest import ROOT

NEEDED = ("freq-sweep/robot1", "freq-sweep/robot2", "prior-generation/robot1")


def test_two_simulated_runs_in_parallel_share_the_rig_and_their_needed_runs(tmp_path):
    for folder in ("recipes", "hardware_profiles"):
        shutil.copytree(ROOT / folder, tmp_path / folder, symlinks=True)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    runs = [subprocess.Popen([sys.executable, "-m", "gaitctl", "run", "recipes/bo_prior.yaml", "--seed", str(seed),
                              "--output", f"out/{seed}", "--set", "budget.trials=2", "--set", "confirm.repeats=0",
                              "-q"], cwd=tmp_path, env=env, stderr=subprocess.PIPE, text=True)
            for seed in (1, 2)]
    errors = [run.communicate(timeout=120)[1] for run in runs]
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
    probe = "from gaitctl.riglock import rig_lock\nimport sys\nwith rig_lock(sys.argv[1]): pass\n"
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
