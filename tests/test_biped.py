"""The biped simulator's physical properties, its robot's resets and resume, and eq. 8-11."""

from dataclasses import replace

import numpy as np
import pytest

from gaitctl.core.space import ParameterSpace, Structured
from gaitctl.core.trial import FinishedTrial, Measurement, TrialStatus
from gaitctl.systems.biped.actor_critic import ActorCritic, ActorCriticConfig, initial_value
from gaitctl.systems.biped.analysis import Eigenvalue, Spread, start_up
from gaitctl.systems.biped.feedback import BipedFeedback, BipedFeedbackConfig, law
from gaitctl.systems.biped.model import FLAT, G_EARTH, Body, Plant, Terrain
from gaitctl.systems.biped.returnmap import bootstrap, fixed_point, next_crossing
from gaitctl.systems.biped.robot import Biped, BipedConfig, cost
from gaitctl.systems.biped.tiles import Axis, TilePolicy, passive
from gaitctl.systems.biped.walker import Noise, State, Walker

QUIET = Noise(0.0, 0.0, 0.0)
SPACE = ParameterSpace({"policy": Structured(structured=True), "noise": Structured(structured=True)})


def walk(policy, start, steps, terrain=FLAT, noise=QUIET, seed=0):
    walker, state, rng = Walker(Body(), noise=noise), State.crossing(start), np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        step, state = walker.step(state, policy, terrain, rng)
        out.append(step)
        if step.outcome != "crossed":
            break
    return out


def feedback_policy():
    return TilePolicy.of(law(BipedFeedbackConfig()), Axis(-0.3, 0.3, 41), Axis(-2.0, 2.0, 41))


def halting_policy():
    # both ankles driven outwards at the touch-down: the old stance foot does not rise
    weights = np.zeros(35)
    weights[17] = -0.1
    return TilePolicy(Axis(-0.3, 0.3, 5), Axis(-2.0, 2.0, 7), list(weights))


def energy(plant, phi, dphi):
    gx, gy, _, _ = plant.com(phi, phi)
    return 0.5 * (plant.m * (gx * gx + gy * gy) + plant.I) * dphi ** 2 + plant.m * G_EARTH * gy


def test_touchdown_keeps_angular_momentum_about_the_new_contact():
    body = Body()
    plant = Plant(body, FLAT)
    _, new_rate = plant.impact(0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # rolling back onto the other foot
    k2, h2, d2 = body.gyration ** 2, body.com_height ** 2, body.half_spacing ** 2
    assert new_rate == pytest.approx((k2 + h2 - d2) / (k2 + h2 + d2), rel=1e-12)


def test_energy_is_conserved_between_touchdowns_without_losses():
    body = replace(Body(), rolling_damping=0.0)
    plant = Plant(body, FLAT)
    step = plant.stepper(1)
    still = (0.0,) * 9  # the stance ankle's angle, rate and acceleration at start, middle and end
    phi, dphi = 0.0, 0.8
    start = energy(plant, phi, dphi)
    for _ in range(30):  # 0.3 s of one stance, ankles held
        phi, dphi = step(phi, dphi, 0.01, *still, 0.0)
    assert phi > 0.02 and energy(plant, phi, dphi) == pytest.approx(start, rel=1e-6)


def test_the_rk4_stepper_agrees_with_solve_ivp_under_a_moving_ankle():
    """The hand-rolled integrator against scipy's adaptive solver at tight tolerance, one
    stance of 0.4 s with the ankle servo tracking a new command every control period and a
    disturbance torque: the stepper's error stays at RK4's h^4 level, the servo's closed form
    at rounding level."""
    from scipy.integrate import solve_ivp

    from gaitctl.systems.biped.servo import Servo
    from gaitctl.systems.biped.walker import CONTROL_PERIOD

    plant, servo = Plant(Body(), Terrain(lateral_slope=0.02)), Servo()
    w, z = servo.natural_frequency, servo.damping
    f, step = plant.acceleration(-1), plant.stepper(-1)
    commands = 0.04 * np.sin(np.arange(40) * 0.7)
    torque = 0.03

    def rhs(_, y, u):  # (phi, phi', alpha, alpha') with the servo's own ODE
        ddalpha = -w * w * (y[2] - u) - 2 * z * w * y[3]
        return [y[1], f(y[0], y[1], y[2], y[3], ddalpha, torque), y[3], ddalpha]

    y, errors = np.array([0.0, 0.7, 0.0, 0.0]), []
    phi, dphi, alpha, rate = 0.0, 0.7, 0.0, 0.0
    h = CONTROL_PERIOD
    for u in commands:
        y = solve_ivp(rhs, (0, h), y, args=(u,), rtol=1e-11, atol=1e-13).y[:, -1]
        stages = []
        for dt in (0.0, 0.5 * h, h):
            p = servo.propagator(dt)
            a, r = u + p[0] * (alpha - u) + p[1] * rate, p[2] * (alpha - u) + p[3] * rate
            stages += [a, r, -w * w * (a - u) - 2 * z * w * r]
        phi, dphi = step(phi, dphi, h, *stages, torque)
        alpha, rate = stages[6], stages[7]
        errors.append((abs(phi - y[0]), abs(dphi - y[1]), abs(alpha - y[2])))
    # measured: 5.7e-7 rad, 2.5e-6 rad/s (the state estimate's noise is 0.005 rad, 0.05 rad/s)
    assert np.all(np.max(errors, axis=0) < (2e-6, 1e-5, 1e-11))
    assert phi > 0.03  # it rolled well onto the foot: the comparison covered a real swing


def test_the_walkers_mirrored_lookup_is_the_policys_command_clipped():
    rng = np.random.default_rng(2)
    policy = TilePolicy(Axis(-0.3, 0.3, 5), Axis(-2.0, 2.0, 7), list(rng.normal(0, 0.2, 35)))
    commands, clip = policy.mirrored(0.15), lambda u: min(max(u, -0.15), 0.15)
    for roll, rate in zip(rng.uniform(-0.4, 0.4, 300), rng.uniform(-2.5, 2.5, 300)):
        (u_right, k_right), (u_left, k_left) = policy.command(roll, rate), policy.command(-roll, -rate)
        assert commands(roll, rate) == (clip(u_right), k_right, clip(u_left), k_left)


def test_passive_rocking_on_flat_ground_decays_to_standing_still():
    steps = walk(passive(), 0.8, 300)
    speeds = [s.true_roll_velocity for s in steps[:-1]]
    assert all(b < a for a, b in zip(speeds, speeds[1:]))
    assert steps[-1].outcome == "halted" and steps[-1].true_roll_velocity == 0.0  # both feet down


@pytest.mark.parametrize("start", [0.15, 0.4, 0.7, 1.0, 1.3])
def test_with_the_ankles_still_the_only_fixed_point_is_standing(start):
    rng = np.random.default_rng(0)
    assert next_crossing(Walker(Body(), noise=QUIET), passive(), FLAT, start, rng) < start
    assert fixed_point(Walker(Body(), noise=QUIET), passive(), FLAT) is None


def test_the_ankles_add_energy():
    passive_steps, pumped = walk(passive(), 0.3, 10), walk(feedback_policy(), 0.3, 10)
    assert passive_steps[-1].true_roll_velocity < 0.3 < 0.7 < pumped[0].true_roll_velocity
    assert pumped[1].true_roll_velocity > 0.9


def test_the_desired_state_is_reachable_and_held():
    steps = walk(feedback_policy(), 0.4, 40)
    assert all(s.outcome == "crossed" for s in steps)
    assert all(abs(s.true_roll_velocity - 1.0) < 0.1 for s in steps[-10:])
    assert min(s.clearance for s in steps[-10:]) > 0.002


def test_from_a_slow_reset_the_hand_designed_law_walks_before_the_next_one_and_w_0_never():
    """The share of walks that reach the desired gait within 10 s."""
    law_shares = start_up(feedback_policy(), Walker(Body()), 0, speeds=(0.1, 0.4), trials=3)
    assert law_shares[0] > 0.0 and law_shares[1] == 1.0
    assert start_up(passive(), Walker(Body()), 0, speeds=(0.4, 0.8), trials=2) == [0.0, 0.0]


def test_below_its_centre_tile_a_5_x_7_policy_gives_both_ankles_one_command():
    # rocking from 0.2 rad/s stays inside the centre tile (|roll| < 0.06, |rate| < 0.29), which
    # the mirror maps onto itself: whatever the weights, the ankles hold one constant command
    policy = TilePolicy(Axis(-0.3, 0.3, 5), Axis(-2.0, 2.0, 7), list(np.random.default_rng(3).normal(0, 0.05, 35)))
    steps = walk(policy, 0.2, 3)
    assert all(s.tiles == [17] for s in steps)


def test_lift_rate_is_the_time_derivative_of_the_swing_foots_height():
    plant, rng, h = Plant(Body(), FLAT), np.random.default_rng(2), 1e-7
    for _ in range(20):
        phi, alpha, swing = rng.uniform(-0.2, 0.2, 3)
        dphi, dalpha, dswing = rng.uniform(-1.5, 1.5, 3)
        ahead = plant.lift(phi + h * dphi, alpha + h * dalpha, swing + h * dswing)
        behind = plant.lift(phi - h * dphi, alpha - h * dalpha, swing - h * dswing)
        assert plant.lift_rate(phi, dphi, alpha, dalpha, swing, dswing) == pytest.approx(
            (ahead - behind) / (2 * h), abs=1e-8)


def test_the_first_step_from_both_feet_down_reports_the_clearance_of_its_swings():
    # one foot is down at the start, so the step has one touch-down; the other swing is still
    # in the air at the crossing (it used to count as a scuff, 0 mm, on every step after a reset)
    first = [walk(feedback_policy(), v, 1)[0] for v in (0.9, 1.0, 1.05)]
    assert all(s.outcome == "crossed" and s.clearance > 0.002 for s in first)
    assert [s.touchdowns for s in first].count(1) >= 2


def test_a_step_reports_its_swings_airtime_and_sagittal_advance():
    # the hand-designed gait swings each foot for about the passive gait's swing (0.6 s) and
    # takes full 6.5 cm steps; w = 0 rocking slowly on flat ground swings briefly and scuffs
    fast, slow = walk(feedback_policy(), 1.0, 3)[-1], walk(passive(), 0.3, 1)[0]
    assert 0.55 < fast.airtime < 0.7 and fast.advance == pytest.approx(Body().step_length)
    assert slow.airtime < 0.4 and 0.0 < slow.advance < 0.5 * Body().step_length
    assert fast.friction_demand is fast.min_normal is fast.max_ankle_torque is fast.slips is None  # not modelled
    # a swing that spans the crossing keeps its airtime into the next step (State.air)
    walker, rng = Walker(Body(), noise=QUIET), np.random.default_rng(0)
    step, state = walker.step(State.crossing(1.0), feedback_policy(), FLAT, rng)
    assert State.from_list(state.as_list()) == state and State.from_list(state.as_list()[:10]).air == 0.0


def test_standing_still_on_both_feet_is_held_until_the_ankles_unload_a_foot():
    standing = State.standing()
    assert (standing.phi, standing.dphi, standing.ankles) == (0.0, 0.0, [0.0] * 4)
    plant = Plant(Body(), FLAT)
    assert plant.lift(standing.phi, standing.ankles[0], standing.ankles[2]) == pytest.approx(0.0, abs=1e-12)
    # w = 0 stands: both feet carry the body for the step's 4 s, no touch-down, no roll
    step, end = Walker(Body(), noise=Noise()).step(standing, passive(), FLAT, np.random.default_rng(0), record=True)
    assert step.outcome == "halted" and step.touchdowns == 0 and max(abs(r) for _, r in step.trajectory) < 1e-3
    # on both feet at rest each carries half the weight
    from gaitctl.systems.biped.servo import Servo
    from gaitctl.systems.biped.walker import _Integration

    held = _Integration(plant, Servo(), standing, FLAT, np.zeros(4))
    half = 0.5 * plant.m * G_EARTH
    assert held.double and held._normal_forces(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) == pytest.approx((half, half, True))
    # one command to both ankles rolls both feet alike and the body stays level on them; rolled
    # inwards until the contacts meet, it tips onto one foot
    for command, stands in ((-0.1, True), (-0.03, True), (0.03, True), (0.1, False)):
        weights = np.zeros(35)
        weights[17] = command
        both = TilePolicy(Axis(-0.3, 0.3, 5), Axis(-2.0, 2.0, 7), list(weights))
        step, _ = Walker(Body(), noise=QUIET).step(standing, both, FLAT, np.random.default_rng(0), record=True)
        assert (step.touchdowns == 0 and max(abs(r) for _, r in step.trajectory) < 1e-6) == stands, command
    # the right ankle alone tilting the body towards its foot unloads the left one: the body
    # rolls onto the right foot (theta_roll < 0) and the left lifts off the ground
    class RightAnkle(TilePolicy):
        def mirrored(self, limit):
            return lambda roll, rate: (0.1, 17, 0.0, 17)

    step, end = Walker(Body(), noise=QUIET).step(standing, RightAnkle(Axis(-0.3, 0.3, 5), Axis(-2.0, 2.0, 7), [0.0] * 35),
                                                 FLAT, np.random.default_rng(0), record=True)
    assert end.side == -1 and min(r for _, r in step.trajectory) < -0.05 and end.lift > 0.001


def test_a_step_that_halts_ends_standing_still_whatever_the_ankles_do():
    # both ankles driven outwards press the old stance foot into the ground at the touch-down
    # while the servos still move: the step reports standing still, not the ankle's rate
    step, end = Walker(Body(), noise=QUIET).step(State.crossing(0.1), halting_policy(), FLAT, np.random.default_rng(0))
    assert step.outcome == "halted" and abs(end.ankles[1]) > 0.3  # the stance servo is moving
    assert step.roll_velocity == step.true_roll_velocity == 0.0 and step.roll == pytest.approx(0.0, abs=1e-12)
    assert cost(step.roll, step.roll_velocity, 1.0) == pytest.approx(0.5)


def test_a_touchdown_with_the_old_foot_lifting_walks_on_however_the_new_foot_rolls():
    # a middle-row pump: at its first touch-down the servos carry the new stance foot's roll
    # rate negative while the body rolls on and lifts the old foot; that step used to be
    # taken for standing still
    weights = np.zeros(35)
    weights[16], weights[18] = 0.06, -0.06
    policy = TilePolicy(Axis(-0.3, 0.3, 5), Axis(-2.0, 2.0, 7), list(weights))
    step, _ = Walker(Body(), noise=QUIET).step(State.crossing(0.3), policy, FLAT, np.random.default_rng(0))
    assert step.outcome == "crossed" and step.true_roll_velocity > 0.6


def test_each_ankle_keeps_its_own_command_through_a_touchdown():
    from gaitctl.systems.biped.servo import Servo
    from gaitctl.systems.biped.walker import CONTROL_PERIOD, _Integration

    plant, servo = Plant(Body(), FLAT), Servo()
    s = _Integration(plant, servo, State.crossing(1.0), FLAT, np.zeros(4))
    u_left, u_right = 0.03, -0.02  # different set-points, so a swap would show
    p = servo.propagator(CONTROL_PERIOD)
    while s.touchdowns == 0:
        side, (a, r, b, q) = s.side, s.ankles
        left, right = ((a, r), (b, q)) if side > 0 else ((b, q), (a, r))
        assert s.advance(CONTROL_PERIOD, u_left, u_right, 0.0) is None
    assert s.side == -side  # this period held the touch-down: the stance changed inside it
    for (angle, rate), u, now in ((left, u_left, s.ankles[2:]), (right, u_right, s.ankles[:2])):
        e = angle - u  # the servo's closed form over the whole period, towards its own command
        assert now == pytest.approx((u + p[0] * e + p[1] * rate, p[2] * e + p[3] * rate), abs=1e-12)


def test_the_ramp_is_the_passive_walkers_energy_source():
    point = fixed_point(Walker(Body(), noise=QUIET), passive(), Terrain(ramp=0.03))
    assert point == pytest.approx(1.0, abs=0.01)  # the calibration's target


@pytest.mark.parametrize("change", [{"lateral_slope": 0.03}, {"rolling_damping": 0.05}, {"bumps_mm": 3.0},
                                    {"ramp": 0.02}])
def test_terrain_changes_the_dynamics(change):
    flat = [s.true_roll_velocity for s in walk(passive(), 0.9, 6, seed=4)]
    other = [s.true_roll_velocity for s in walk(passive(), 0.9, 6, Terrain(**change), seed=4)]
    assert max(abs(a - b) for a, b in zip(flat, other)) > 0.01


def test_each_foothold_is_its_own_draw_so_the_two_floors_do_not_drift_apart():
    # the next foothold's height was drawn relative to the last one's, so the heights of the
    # two feet's floors random-walked: 2.2 mm apart after five steps of 1 mm bumps, and the
    # hand-designed law fell or stopped in 9 of 20 walks of 15 steps
    walker, terrain, relative = Walker(Body(), noise=QUIET), Terrain(bumps_mm=1.0), []
    for seed in range(20):
        state, rng = State.crossing(1.0), np.random.default_rng(seed)
        for n in range(15):
            step, state = walker.step(state, feedback_policy(), terrain, rng)
            assert step.outcome == "crossed"
            if n >= 5:
                relative.append(state.foothold)
    assert np.std(relative) < 0.0016  # two independent 1 mm draws: sqrt(2) mm apart


def test_disturbances_and_estimates_are_seeded():
    a, b = walk(passive(), 0.9, 5, noise=Noise(), seed=3), walk(passive(), 0.9, 5, noise=Noise(), seed=3)
    c = walk(passive(), 0.9, 5, noise=Noise(), seed=4)
    assert [s.roll_velocity for s in a] == [s.roll_velocity for s in b] != [s.roll_velocity for s in c]
    assert any(s.roll_velocity != s.true_roll_velocity for s in a)


def test_eigenvalue_fit_recovers_a_known_linear_map():
    rng = np.random.default_rng(1)
    rows = []
    for _ in range(40):
        x, equilibrium = rng.uniform(-1, 1), rng.uniform(0.8, 1.2)
        row = []
        for _ in range(30):
            row.append(equilibrium + x)
            x = 0.6 * x + rng.normal(0, 0.01)
        rows.append(row)
    value, low, high = bootstrap(np.array(rows), draws=200)
    assert low < 0.6 < high and value == pytest.approx(0.6, abs=0.03) and high - low < 0.1


@pytest.mark.filterwarnings("error")
def test_an_eigenvalue_no_walk_can_fit_is_nan_without_a_numpy_warning():
    fell = np.full((40, 30), np.nan)  # every walk fell: the robot made no crossings to fit
    assert all(np.isnan(bootstrap(fell, draws=50)))
    fits = tuple(Eigenvalue("learned", "flat", *bootstrap(fell, draws=50), 0, fell) for _ in range(5))
    assert np.isnan(Spread("learned", "flat", fits, None, None).median)  # the report's "no fit at any seed"


# -- the robot -----------------------------------------------------------------------------
def robot(**options):
    return Biped(BipedConfig(**options), space=SPACE, seed=0)


def params(policy=None):
    policy = policy or passive()
    return {"policy": policy.as_params(), "noise": [0.0] * policy.size}


def finished(index, p, execution):
    return FinishedTrial(index, p, TrialStatus.COMPLETED, execution.truth,
                         (Measurement(execution.truth, execution.observations),))


def test_a_trial_is_one_step_and_the_robot_walks_on_between_trials():
    walker = robot(start_roll_velocity=0.9)
    first = walker.execute(params(), np.random.default_rng(0))
    second = walker.execute(params(), np.random.default_rng(1))
    seen = first.observations
    assert first.events == [{"event": "reset", "when": "before", "reason": "start", "roll_velocity": 0.9}]
    assert second.observations["start_roll_velocity"] == seen["roll_velocity"]
    assert first.truth == -cost(seen["roll"], seen["roll_velocity"], 1.0) == -seen["cost"]
    assert 0.6 < seen["duration_s"] < 1.6 and seen["tiles"] and seen["outcome"] == "crossed"
    assert seen["airtime_s"] > 0.3 and seen["advance_mm"] == pytest.approx(65.0) and seen["slips"] is None
    assert seen["friction_demand"] is seen["min_normal_n"] is seen["max_ankle_torque_nm"] is None


def test_resets_when_halted_every_ten_seconds_and_too_slow_if_asked_as_events():
    halted = robot(start_roll_velocity=0.1).execute(params(halting_policy()), np.random.default_rng(0))
    assert halted.observations["outcome"] == "halted"
    assert [(e["when"], e["reason"]) for e in halted.events] == [("before", "start"), ("after", "halted")]
    # a crossing below 0.1 rad/s resets only with reset.too_slow; the paper's resets (halting
    # standing still, 10 s of walking) leave the slow rocking to the controller
    assert robot().config.reset.too_slow is False
    kept = robot(start_roll_velocity=0.1).execute(params(), np.random.default_rng(0))
    assert kept.observations["outcome"] == "crossed" and kept.observations["true_roll_velocity"] < 0.1
    assert [e["reason"] for e in kept.events] == ["start"]
    slow = robot(start_roll_velocity=0.1, reset={"too_slow": True}).execute(params(), np.random.default_rng(0))
    assert slow.observations["outcome"] == "crossed" and slow.events[-1]["reason"] == "too slow"
    assert slow.events[-1]["crossing_velocity"] == slow.observations["true_roll_velocity"] < 0.1
    walking = robot(start_roll_velocity=0.9)
    policy = feedback_policy()
    clock, reasons = 0.0, []
    for i in range(14):
        execution = walking.execute(params(policy), np.random.default_rng(i))
        clock += execution.observations["duration_s"]
        reasons += [(round(clock, 1), e["reason"]) for e in execution.events if e["reason"] != "start"]
    assert reasons and reasons[0][1] == "10 s of walking" and 10.0 <= reasons[0][0] < 11.5


def test_resets_favour_the_least_visited_states():
    walker = robot()
    walker.visits[:] = 50.0
    walker.visits[3] = 0.0
    r = walker.config.reset
    width = (r.high - r.low) / r.bins
    picks = [walker._reset(np.random.default_rng(i), "halted", "after")["roll_velocity"] for i in range(300)]
    chosen = np.array([int((p - r.low) / width) for p in picks])
    assert np.mean(chosen == 3) > 0.5 and len(set(chosen)) > 3


def test_replay_restores_the_walk_exactly():
    policy = feedback_policy()
    original = robot()
    trials = []
    for i in range(8):
        execution = original.execute(params(policy), np.random.default_rng(i))
        trials.append(finished(i, params(policy), execution))
    resumed = robot()
    for trial in trials[:5]:
        resumed.replay(trial)
    for i in range(5, 8):
        again = resumed.execute(params(policy), np.random.default_rng(i))
        assert again.observations == trials[i].observations


def test_terrain_changes_from_a_step_on_and_says_so_before_that_step():
    walker = robot(terrain_changes=[{"from_step": 3, "lateral_slope": 0.02}])
    assert walker.terrain(2) == Terrain() and walker.terrain(3) == Terrain(lateral_slope=0.02)
    events = [walker.execute(params(), np.random.default_rng(i)).events for i in range(5)]
    changes = [(i, e) for i, step in enumerate(events) for e in step if e["event"] == "terrain"]
    assert changes == [(3, {"event": "terrain", "when": "before", "lateral_slope": 0.02, "ramp": 0.0,
                            "rolling_damping": 0.0, "bumps_mm": 0.0})]


@pytest.mark.parametrize("options", [{"terrain": {"ramp": 0.5}}, {"terrain_changes": [{"from_step": 2, "ramp": 0.5}]},
                                     {"terrain_changes": [{"from_step": 2, "bumps_mm": -1.0}]}])
def test_a_terrain_and_a_change_of_it_have_the_same_ranges(options):
    import pydantic

    with pytest.raises(pydantic.ValidationError):
        BipedConfig(**options)


def test_a_terrain_change_changes_the_fields_it_names_and_keeps_the_others():
    walker = robot(terrain={"ramp": 0.027}, terrain_changes=[{"from_step": 2, "bumps_mm": 2.0},
                                                              {"from_step": 4, "ramp": 0.0}])
    assert [walker.terrain(step) for step in (1, 2, 4)] == [
        Terrain(ramp=0.027), Terrain(ramp=0.027, bumps_mm=2.0), Terrain(bumps_mm=2.0)]


# -- the learner ---------------------------------------------------------------------------
def observed(start, end, tiles, score):
    return {"start_roll_velocity": start, "roll_velocity": end, "tiles": tiles, "target_roll_velocity": 1.0,
            "cost": -score}


def test_updates_follow_equations_8_to_11():
    gamma, eta_w, eta_v = 0.2, 0.5, 0.3
    learner = ActorCritic(ActorCriticConfig(gamma=gamma, eta_w=eta_w, eta_v=eta_v), space=SPACE)
    v = initial_value(learner.value_axis, 1.0, gamma)
    assert learner.estimate(0.5) == 0.0 and v[learner.value_axis.index(0.5)] == pytest.approx(0.125 / 0.8)
    z1, z2 = np.linspace(-0.01, 0.01, 35), np.linspace(0.02, -0.02, 35)
    steps = [(0.5, 0.7, [3, 10], -0.045, z1), (0.7, 0.95, [10, 17, 24], -0.00125, z2)]
    w, e = np.zeros(35), np.zeros(35)
    for n, (start, end, tiles, score, z) in enumerate(steps):
        p = {"policy": learner.policy().as_params(), "noise": z.tolist()}
        learner.tell(FinishedTrial(n, p, TrialStatus.COMPLETED, score,
                                   (Measurement(score, observed(start, end, tiles, score)),)))
        k_start, k_end = learner.value_axis.index(start), learner.value_axis.index(end)
        delta = -score + gamma * v[k_end] - v[k_start]                      # eq. 8
        b = np.isin(np.arange(35), tiles).astype(float)
        e = gamma * e + b * z                                                # eq. 9
        w = w - eta_w * delta * e                                            # eq. 10
        v[k_start] += eta_v * delta                                          # eq. 11
        np.testing.assert_allclose(learner.weights, w, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(learner.trace, e, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(learner.value, v, rtol=1e-12)
    assert set(np.flatnonzero(learner.weights)) <= {3, 10, 17, 24}  # only tiles used in some step move


def test_a_weight_stays_within_the_commands_the_servos_execute():
    # a costly step with large noise would push the used weights far beyond +-0.15 rad, where
    # they command nothing more: they stop at the limit, the unused ones stay at 0
    learner = ActorCritic(ActorCriticConfig(eta_w=50.0), space=SPACE)
    z = np.where(np.arange(35) % 2, 0.1, -0.1)
    p = {"policy": learner.policy().as_params(), "noise": z.tolist()}
    learner.tell(FinishedTrial(0, p, TrialStatus.COMPLETED, -0.9, (Measurement(-0.9, observed(0.2, 0.1, [3, 4], -0.9)),)))
    assert list(learner.weights[[3, 4]]) == [-0.15, 0.15] and not np.delete(learner.weights, [3, 4]).any()


def test_exploration_is_gaussian_per_weight_and_frozen_when_not_learning():
    learner = ActorCritic(ActorCriticConfig(sigma=0.02), space=SPACE)
    draws = np.array([learner.ask(np.random.default_rng(i))["noise"] for i in range(400)])
    assert draws.shape == (400, 35) and abs(draws.std() - 0.02) < 0.001 and abs(draws.mean()) < 0.001
    frozen = ActorCritic(ActorCriticConfig(learn=False), space=SPACE)
    assert frozen.ask(np.random.default_rng(0))["noise"] == [0.0] * 35


def test_the_hand_designed_controller_never_changes():
    controller = BipedFeedback(space=SPACE)
    assert controller.ask(np.random.default_rng(0)) == controller.ask(np.random.default_rng(1))


# -- the walking step and the eigenvalues, as the report measures them -----------------------
def test_a_walking_step_is_off_the_ground_long_enough_lands_ahead_and_clears():
    from gaitctl.systems.biped.analysis import walking_step

    walking = {"outcome": "crossed", "airtime_s": 0.6, "advance_mm": 65.0, "clearance_mm": 4.0}
    assert walking_step(walking, 0.75, 2.0, swing_s=0.62) is True
    rocking = {"outcome": "crossed", "airtime_s": 0.3, "advance_mm": 20.0, "clearance_mm": 0.6}  # w = 0 at 0.3 rad/s
    assert walking_step(rocking, 0.75, 2.0, swing_s=0.62) is False
    for change in ({"airtime_s": 0.4}, {"advance_mm": 0.0}, {"clearance_mm": 1.9}, {"outcome": "halted"}):
        assert walking_step({**walking, **change}, 0.75, 2.0, swing_s=0.62) is False, change
    assert walking_step({**walking, "airtime_s": 0.4}, 0.5, 2.0, swing_s=0.62) is True  # a lower share
    assert walking_step({"outcome": "crossed", "clearance_mm": 4.0}) is None  # a log from before the airtime


def test_on_the_frontal_model_the_hand_designed_law_walks_and_w_0_rocks_to_a_halt():
    from gaitctl.systems.biped.analysis import passive_swing_s, walking_step

    swing = passive_swing_s(Walker(Body(), noise=Noise()))  # noise-free whatever the walker's noise
    assert 0.55 < swing < 0.7 and swing == passive_swing_s(Walker(Body(), noise=QUIET))

    def walks(policy, start, steps):
        return [walking_step({"outcome": s.outcome, "airtime_s": s.airtime, "advance_mm": 1000 * s.advance,
                              "clearance_mm": 1000 * s.clearance}) for s in walk(policy, start, steps, noise=Noise())]

    assert all(walks(feedback_policy(), 0.4, 40)[3:])
    rocking = walks(passive(), 1.0, 40)
    assert rocking[0] and not any(rocking[20:])  # the passive walker on flat walks a few steps on its energy
    assert not any(walks(passive(), 0.4, 20))


class _KnownMap:
    """A walker whose return map is x -> 0.4 + 0.6 x - 0.2 (x - 1)^2 (fixed point 1.0, slope 0.6
    there), its noise added to the crossing when it has any."""

    noise = Noise()

    def step(self, state, policy, terrain, rng, record=False):
        from gaitctl.systems.biped.walker import Step

        x = state.dphi
        later = 0.4 + 0.6 * x - 0.2 * (x - 1.0) ** 2 + self.noise.roll_velocity * rng.standard_normal()
        return Step("crossed", 0.0, later, later, 1.0, 0.004, [], 2), State.crossing(later)


def test_the_noise_free_slope_is_the_maps_derivative_at_its_fixed_point():
    from gaitctl.systems.biped.analysis import noise_free_slope

    walker = _KnownMap()
    point, local = noise_free_slope(walker, passive(), FLAT)
    assert point == pytest.approx(1.0, abs=1e-4) and local == pytest.approx(0.6, abs=1e-3)
    assert noise_free_slope(walker, passive(), FLAT, h=0.1, at=0.5)[1] == pytest.approx(0.6 + 0.2, abs=1e-9)
    assert walker.noise == Noise()  # the quiet copy is the one walked


def test_the_eigenvalue_over_evaluation_seeds_is_a_spread_beside_the_noise_free_slope():
    from gaitctl.systems.biped.analysis import eigenvalue_spread

    spread = eigenvalue_spread("hand-designed feedback", feedback_policy(), FLAT, Walker(Body()), "flat",
                               seeds=(0, 1, 2), trials=3, crossings=8)
    assert [f.trials for f in spread.fits] == [3, 3, 3] and len(set(spread.values)) == 3
    assert min(spread.values) <= spread.median <= max(spread.values)
    assert spread.fixed_point == pytest.approx(0.98, abs=0.01) and spread.slope == pytest.approx(0.23, abs=0.02)
    assert spread.wide_slope is not None and spread.wide_slope != spread.slope
