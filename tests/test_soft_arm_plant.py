"""The soft arm's nonlinear plant: each effect on against off shows its signature; the session runs
on across executions, is the same for the same seeds, and a resumed run continues it exactly
from the logged state (from rest, and saying so, when the log holds none); its options are
validated; the docs' calibration table is the script's."""

import json
from dataclasses import replace

import numpy as np
import pytest
from conftest import ROOT
from helpers import recipe_script
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.space import Continuous, ParameterSpace
from gaitctl.core.trial import FinishedTrial, Measurement, TrialStatus
from gaitctl.report.docsections import section_body
from gaitctl.systems.soft_arm import calibrate, measure, tasks
from gaitctl.systems.soft_arm.plant import Effects, Plant, Session
from gaitctl.systems.soft_arm.pneumatics import Valves
from gaitctl.systems.soft_arm.robot import SoftArm, SoftArmConfig

SPACE = ParameterSpace({n: Continuous(low=0, high=90, unit="kPa") for n in tasks.dimension_names()})
GAIT = tasks.params_from_gait(np.clip(45 + np.random.default_rng(3).normal(0, 20, (6, 8)), 0, 90))
SHORT = {"babbling_cycles": 6}


def plant(**effects) -> Plant:
    """The committed plant, noise and drift off unless asked for, `effects` changed."""
    return Plant(effects=Effects(**{"noise": False, "drift": False, **effects}))


def bend(arm: Plant, *pressures) -> np.ndarray:
    """The static bend angles (rad) of the proximal module for chamber pressures (3,) each."""
    drive = Session(arm).drive(np.array([[*p, 0, 0, 0] for p in pressures], float))
    return drive[:, 0] * arm.geometry.lengths_mm[0]


def test_bending_saturates_and_stiffens_with_pressure():
    low, high = np.linalg.norm(bend(plant(), (30, 0, 0), (90, 0, 0)), axis=1)
    assert high / 90 < 0.75 * low / 30  # per kPa at 90 kPa well below that at 30 kPa
    low, high = np.linalg.norm(bend(plant(stiffness=False, gravity=False), (30, 0, 0), (90, 0, 0)), axis=1)
    assert high / 90 == pytest.approx(low / 30, rel=1e-9)
    curve = measure.bending_curve(plant(), (30, 60, 90))  # and so does the tip's travel
    assert curve[2] - curve[1] < 0.8 * (curve[1] - curve[0])


def test_a_chamber_pushes_less_with_its_neighbours_pressurised():
    alone = dict(stiffness=False, gravity=False)
    for coupled in (True, False):
        one, two, both = bend(plant(**alone, coupling=coupled), (45, 0, 0), (0, 45, 0), (45, 45, 0))
        error = np.linalg.norm(both - one - two) / np.linalg.norm(one + two)
        assert (error > 0.08) if coupled else (error < 1e-9), (coupled, error)


def chamber_t50(valves: Valves, kpa: float = 60.0) -> tuple[float, float]:
    """Time (s) to half of a 0 -> kpa fill and of the venting back, of one chamber's pressure."""
    p, trace = np.zeros(1), []
    for setpoint in [kpa] * 300 + [0.0] * 300:
        p = valves.step(p, np.array([setpoint]), 0.01)
        trace.append(p[0])
    trace = np.array(trace)
    return float(np.argmax(trace >= kpa / 2) + 1) * 0.01, float(np.argmax(trace[300:] <= kpa / 2) + 1) * 0.01


def test_the_valves_fill_faster_than_the_chambers_vent_with_a_physical_lag():
    fill, vent = chamber_t50(Plant().valves)
    assert 0.05 < fill < 0.3 and vent > 1.5 * fill  # venting discharges through the chamber's own pressure
    assert chamber_t50(replace(Plant().valves, supply_kpa=100.0))[0] > 1.3 * fill  # a lower supply fills slower
    assert chamber_t50(replace(Plant().valves, flow_limit_l_s=0.05))[0] > 2 * fill  # so does a lower rated flow
    tip_fill, tip_vent = measure.step_t50(plant())
    assert tip_vent > 1.5 * tip_fill
    ideal_fill, ideal_vent = measure.step_t50(plant(pneumatics=False))
    assert abs(ideal_fill - ideal_vent) < 0.02 and ideal_fill < tip_fill


def test_two_bending_modes_give_two_resonance_peaks():
    periods = (0.33, 0.45, 0.6)
    two = [calibrate.amplitude(plant(), p, cycles=8) for p in periods]
    one = [calibrate.amplitude(plant(second_mode=False), p, cycles=8) for p in periods]
    assert two[1] > 1.5 * max(two[0], two[2])  # a peak at the second mode's period
    assert one[0] < one[1] < one[2]  # only the first mode's flank
    assert calibrate.resonant_period(plant()) == pytest.approx(calibrate.RESONANT_PERIOD_S, abs=0.05)


def test_viscoelastic_hysteresis_depends_on_the_rate():
    def added(period):  # loop area the viscoelastic term adds
        return measure.loop_area(plant(), period, cycles=2) - measure.loop_area(plant(viscoelastic=False), period, cycles=2)

    fast, slow = added(2.8), added(28.0)
    assert fast > 100 and fast > 2.5 * slow


def test_gravity_sags_the_tips_and_bends_by_orientation():
    rest = Plant(effects=Effects(noise=False, drift=False)).hold(np.zeros(6))
    assert rest[2] < -2.0 and abs(rest[3]) < 1e-6  # the mount leans towards +x: the plumb line is at -x
    for on in (True, False):
        arm = plant(gravity=on)
        towards, away = (measure._travel(arm, p) for p in ((0, 0, 60, 0, 0, 0), (0, 60, 0, 0, 0, 0)))
        assert (abs(towards - away) > 1.0) if on else (abs(towards - away) < 1e-6), (on, towards, away)
    assert np.allclose(plant(gravity=False).hold(np.zeros(6)), 0.0, atol=1e-9)
    pulled, free = (measure._travel(plant(gravity=on), (0, 0, 60, 0, 0, 0)) for on in (True, False))
    assert pulled < 0.95 * free  # the weight's moment grows with the bend


def test_a_session_split_anywhere_plays_as_one():
    rng = np.random.default_rng(4)
    u = np.clip(45 + np.cumsum(rng.normal(0, 4, (700, 6)), axis=0), 0, 90)
    whole = Session(plant()).run(u, 0.01)
    for cut in (1, 2, 333):  # inside the dead time, and far past it
        session = Session(plant())
        assert np.allclose(np.concatenate([session.run(u[:cut], 0.01), session.run(u[cut:], 0.01)]), whole, atol=1e-9)
    fresh = Session(plant()).run(u[333:], 0.01)
    assert np.abs(fresh - whole[333:]).max() > 5  # not the same as starting there from rest


def test_a_session_restored_from_its_snapshot_through_json_plays_on_bit_for_bit():
    rng = np.random.default_rng(4)
    u = np.clip(45 + np.cumsum(rng.normal(0, 4, (700, 6)), axis=0), 0, 90)
    for arm in (Plant(), plant()):  # noise and drift on (every piece of state moves), and off
        whole = Session(arm)
        whole.run(u[:333], 0.01, np.random.default_rng(1))
        state = json.loads(json.dumps(whole.snapshot()))  # as the run log keeps it
        later = whole.run(u[333:], 0.01, np.random.default_rng(2))
        restored = Session(arm)
        restored.restore(state)
        assert np.array_equal(restored.run(u[333:], 0.01, np.random.default_rng(2)), later)
        assert json.dumps(restored.snapshot()) == json.dumps(whole.snapshot())
    unstarted = Session(Plant())
    unstarted.restore(json.loads(json.dumps(Session(Plant()).snapshot())))
    assert np.array_equal(unstarted.run(u, 0.01, np.random.default_rng(1)), Session(Plant()).run(u, 0.01, np.random.default_rng(1)))


@pytest.mark.parametrize("effects", [{}, {"noise": False}, {"drift": False}])
def test_noise_or_drift_without_a_generator_is_refused(effects):
    with pytest.raises(ValueError, match="draw from a generator"):
        Session(Plant(effects=Effects(**effects))).run(np.full((10, 6), 30.0), 0.01)


def test_the_process_noise_moves_the_tips_alike_at_any_rate():
    def spread(rate_hz, seconds=60.0):
        dt = 1.0 / rate_hz
        held = Session(plant(noise=True)).run(np.full((int(seconds / dt), 6), 30.0), dt, np.random.default_rng(3))
        return held[int(5 / dt):].std(axis=0)  # settled

    slow, fast = spread(100), spread(1000)
    assert np.all(fast > 0.75 * slow) and np.all(fast < 1.33 * slow), (slow, fast)


def robot(**options) -> SoftArm:
    arm = SoftArm(SoftArmConfig(**{**SHORT, **options}), space=SPACE)
    arm.connect()
    return arm


def tips(execution):
    return execution.artifacts["tips"][:, 1:]


def test_the_session_runs_on_and_drifts_across_executions():
    def session(**effects):
        arm = robot(plant_effects={"noise": False, **effects})
        return [arm.execute(GAIT, np.random.default_rng(7)) for _ in range(4)], arm

    steady, _ = session(drift=False)
    assert np.abs(tips(steady[1]) - tips(steady[0])).max() > 1.0  # the second starts where the first ended
    assert np.abs(tips(steady[3]) - tips(steady[1])).max() < 0.05  # and so, from the same state, do the rest
    drifting, arm = session(drift=True)
    assert np.abs(tips(drifting[3]) - tips(drifting[1])).max() > 0.3
    assert arm.session.held_kpa_s > 0 and arm.session.time_s == pytest.approx(4 * steady[0].observations["duration_s"], rel=0.01)
    linear = robot(plant="linear")
    runs = [linear.execute(GAIT, np.random.default_rng(7)).truth for _ in range(2)]
    assert runs[0] == runs[1]  # the linear arm starts from rest each time


def test_process_noise_the_same_seeds_give_the_same_session():
    def executions(arm, seeds):
        return [arm.execute(GAIT, np.random.default_rng(s)) for s in seeds]

    first, second = executions(robot(), (1, 2)), executions(robot(), (1, 2))
    assert [e.truth for e in first] == [e.truth for e in second]
    assert all(np.array_equal(tips(a), tips(b)) for a, b in zip(first, second))
    u = np.tile(np.linspace(20, 60, 6), (300, 1))
    for noise in (True, False):
        a, b = (Session(plant(noise=noise)).run(u, 0.01, np.random.default_rng(s)) for s in (1, 5))
        assert (np.abs(a - b).max() > 0.1) if noise else np.array_equal(a, b), noise


def logged(index, execution, status=TrialStatus.COMPLETED, **dropped):
    """The trial as a resumed run replays it: its observations through the log's JSON."""
    observations = {k: v for k, v in json.loads(json.dumps(execution.observations)).items() if k not in dropped}
    return FinishedTrial(index, GAIT, status, execution.truth, (Measurement(execution.truth, observations),))


def resumed(*trials) -> SoftArm:
    arm = SoftArm(SoftArmConfig(**SHORT), space=SPACE)
    for trial in trials:
        arm.replay(trial)
    arm.connect()
    return arm


def test_a_resumed_run_continues_the_session_exactly_and_one_without_a_logged_state_from_rest():
    whole = robot()
    first, second = (whole.execute(GAIT, np.random.default_rng(s)) for s in (1, 2))
    again = resumed(logged(0, first)).execute(GAIT, np.random.default_rng(2))
    assert again.truth == second.truth and np.array_equal(tips(again), tips(second)) and not again.events
    assert again.observations["plant_state"] == second.observations["plant_state"]
    vented = robot()
    vented.execute(GAIT, np.random.default_rng(1))
    vented.safe_state()  # what a trial abandoned on a fault leaves
    expected = vented.execute(GAIT, np.random.default_rng(2))
    after_fault = resumed(logged(0, first), FinishedTrial(1, GAIT, TrialStatus.ABANDONED, reason="fault"))
    assert after_fault.execute(GAIT, np.random.default_rng(2)).truth == expected.truth != second.truth
    older = resumed(logged(0, first, plant_state=None))  # a log from before the plant logged its state
    from_rest = older.execute(GAIT, np.random.default_rng(2))
    assert from_rest.truth == robot().execute(GAIT, np.random.default_rng(2)).truth != second.truth
    assert [(e["event"], e["when"]) for e in from_rest.events] == [("from_rest", "before")]
    assert "after trial 0" in from_rest.events[0]["reason"]
    assert not older.execute(GAIT, np.random.default_rng(3)).events  # said once


def test_the_safe_state_vents_the_simulated_chambers():
    arm = robot(plant_effects={"noise": False, "drift": False})
    arm.execute(GAIT, np.random.default_rng(1))
    assert arm.session.pressures.max() > 10
    arm.safe_state()
    assert not arm.session.pressures.any() and not arm.session.lines.any()


def test_the_static_reach_of_the_nonlinear_plant():
    point = tasks.static_reach(Plant())
    assert 120 < np.linalg.norm(point) < np.linalg.norm(tasks.static_reach(calibrate.Arm()))  # coupled and stiffer
    assert robot(task="reach").target[1, 2:] == pytest.approx(tasks.beyond_static(Plant(), 25.0))


@pytest.mark.parametrize("robot_line, fragment", [
    ("task: double_loop, plant_effects: {coupling: maybe}", "plant_effects.coupling"),
    ("task: double_loop, plant_effects: {frition: false}", "plant_effects.frition"),
    ("task: double_loop, plant: cubic", "plant"),
    ("task: double_loop, plant: linear, plant_effects: {noise: false}", "plant_effects are the nonlinear plant's"),
])
def test_a_bad_plant_option_exits_2_naming_the_field(tmp_path, robot_line, fragment):
    path = tmp_path / "recipe.yaml"
    path.write_text((ROOT / "recipes" / "soft_arm" / "trajectory.yaml").read_text().replace("task: double_loop", robot_line))
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2 and fragment in result.stderr and "Traceback" not in result.stderr, result.stderr
    good = tmp_path / "good.yaml"
    good.write_text(path.read_text().replace(robot_line, "task: double_loop, plant: linear"))
    assert CliRunner().invoke(app, ["validate", str(good)]).exit_code == 0


def test_the_docs_measurements_table_is_the_script_s():
    docs = (ROOT / "docs" / "soft_arm.md").read_text()
    marker = "<!-- measurements: generated by recipes/soft_arm/update_docs.py -->\n"
    start = docs.index(marker) + len(marker)
    assert docs[start:docs.index("\n<!-- end of measurements -->", start)] == measure.measurements_table()


def _update_docs():
    return recipe_script("soft_arm", "update_docs")


def test_the_docs_embedding_weights_are_what_the_cpg_computes():
    update_docs = _update_docs()
    body = update_docs.embedding_weights()
    assert section_body(ROOT / "docs" / "soft_arm.md", "embedding weights", update_docs.SCRIPT) == body.strip()
    assert "u = 0.443 mu[k] + 0.239 (mu[k-1] + mu[k+1])" in body


def test_the_docs_parameter_table_is_the_committed_plant_s():
    update_docs = _update_docs()
    assert section_body(ROOT / "docs" / "soft_arm.md", "parameters", update_docs.SCRIPT) == update_docs.parameters_table().strip()
    assert "| 5.466 rad/s, 0.3 |" in update_docs.parameters_table()  # read from the plant, not typed
    assert "| 6 rad/s, 0.3 |" in update_docs.parameters_table(replace(Plant(), natural_rad_s=6.0))


def test_the_docs_calibration_table_is_the_script_s():
    docs = (ROOT / "docs" / "soft_arm.md").read_text()
    marker = "<!-- calibration table: generated by recipes/soft_arm/update_docs.py -->\n"
    start = docs.index(marker) + len(marker)
    assert docs[start:docs.index("\n<!-- end of calibration table -->", start)] == calibrate.calibration_table()
