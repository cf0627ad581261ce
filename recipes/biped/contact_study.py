"""Where in a step the 3-D biped's soles slip, leave the floor and saturate the servos, read at
every physics step instead of once a control period, and how that moves with the physics
timestep, the contact's softness and the friction coefficient.

    python recipes/biped/contact_study.py [--steps 40] [--learned results/biped/flat/seed-1/log.jsonl]

Controllers: the hand-designed law (feedback.yaml's), a learned policy (the `final` policy of the
log's `end` record) and w = 0, each walking `--steps` return-map steps on flat ground with the
default noise from a crossing at 0.2 and at 0.8 rad/s (again from there after a halt or a fall;
the resets place the robot at 0.1 - 1.4 rad/s), on the model as built and with one thing changed
at a time. Each physics step is classed by what the soles do: `flight` (neither sole touches),
`landing` (within 30 ms of a sole touching down), `double` (both down), `single` (one down). Per
class: the share of the steps' time, and of the milliseconds on which a sole carrying 5 % of the
weight slid (the material point at its centre of pressure faster than the walker's 5 mm/s), was
at the friction cone (|F_t|/N >= 0.99 mu) or an ankle servo at its torque limit; the net slide is
the vector sum of that material point's motion over the step, its path the distance it travelled.
Then the logged runs' slips, zero-normal steps and falls by the velocity each step started at.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections import Counter
from pathlib import Path

import mujoco
import numpy as np

from gaitctl.systems.biped.body3d import calibrated
from gaitctl.systems.biped.feedback import BipedFeedback, BipedFeedbackConfig
from gaitctl.systems.biped.model import FLAT
from gaitctl.systems.biped.tiles import TilePolicy, passive
from gaitctl.systems.biped.walker import Noise, State
from gaitctl.systems.biped.walker3d import SLIP_SPEED, Walker3D

ROOT = Path(__file__).resolve().parents[2]
LANDING_S = 0.03
CLASSES = ("flight", "landing", "double", "single")
PER_STEP = ("longest flight ms", "hop mm", "slide mm", "path mm")  # a step's own figures, not summed
# (name, timestep, changes to the calibrated body; rate_noise: the gyro's, rad/s)
VARIANTS = (("as built (1 ms, 5 ms contact, mu 0.8)", 0.001, {}),
            ("0.5 ms physics step", 0.0005, {}),
            ("stiffer contact, 2 ms", 0.001, {"contact_time": 0.002}),
            ("softer contact, 10 ms", 0.001, {"contact_time": 0.010}),
            ("mu 0.5", 0.001, {"mu": 0.5}),
            ("mu 1.0", 0.001, {"mu": 1.0}),
            ("servo at half speed, 29.5 rpm", 0.001, {"servo_speed": 0.5 * calibrated().servo_speed}),
            ("exact gyro (no rate noise)", 0.001, {"rate_noise": 0.0}))


class Recorder:
    """Every physics step's contact, read after it. The walker steps MuJoCo through mj_step and
    re-runs a period from mj_setState to locate a crossing; wrapping those two (the walker has no
    per-physics-step hook) sees every step once, the re-run's replacing the first run's."""

    def __init__(self, walker: Walker3D):
        self.walker, self.rows = walker, []
        self._step, self._set = mujoco.mj_step, mujoco.mj_setState

    def __enter__(self):
        def step(m, d, nstep=1):
            for _ in range(nstep):
                self._step(m, d)
                self.rows.append(self.read(m, d))

        def set_state(m, d, state, spec):
            self._set(m, d, state, spec)
            while self.rows and self.rows[-1]["t"] > d.time + 1e-12:
                self.rows.pop()

        mujoco.mj_step, mujoco.mj_setState = step, set_state
        return self

    def __exit__(self, *exc):
        mujoco.mj_step, mujoco.mj_setState = self._step, self._set

    def read(self, m, d) -> dict:
        sim = next(iter(self.walker._sims.values()))
        force = np.zeros(6)
        normal, tangent, moment = np.zeros(2), np.zeros((2, 2)), np.zeros((2, 3))
        for i in range(d.ncon):
            g1, g2 = d.contact.geom[i]
            if g1 in sim.floor or g2 in sim.floor:
                g = g2 if g1 in sim.floor else g1
                if g not in sim.soles:
                    continue
                k = sim.soles.index(g)
                mujoco.mj_contactForce(m, d, i, force)
                if force[0] <= 0.0:
                    continue
                f = d.contact.frame[i]
                normal[k] += force[0]
                tangent[k] += force[1] * f[3:5] + force[2] * f[6:8]
                moment[k] += force[0] * d.contact.pos[i]
        velocity = [self.point_velocity(sim, k, moment[k] / normal[k]) if normal[k] > 0 else np.zeros(2)
                    for k in (0, 1)]
        speed = [float(np.linalg.norm(v)) for v in velocity]
        return {"t": d.time, "normal": normal.copy(), "tangent": np.linalg.norm(tangent, axis=1),
                "speed": speed, "velocity": velocity, "torque": np.abs(d.actuator_force).copy(),
                "height": min(sim.lowest(0)[2], sim.lowest(1)[2]),
                "slewing": bool(np.max(np.abs(d.ctrl)) >= 0.999 * sim.body.servo_speed)}

    @staticmethod
    def point_velocity(sim, i: int, point) -> np.ndarray:
        """The horizontal velocity of sole i's material point at `point`: Walker3D's point_speed
        with its direction, to sum the slide as a vector."""
        wx, wy, wz, vx, vy, _ = sim.data.cvel[sim.feet[i]]
        c = sim.data.subtree_com[sim.root]
        rx, ry, rz = point - c
        return np.array([vx + wy * rz - wz * ry, vy + wz * rx - wx * rz])


def classify(rows: list[dict], weight: float, body) -> dict:
    """The per-class counts of one step's rows."""
    out = Counter()
    last_down, landed, flight, longest, hop = [True, True], -math.inf, 0.0, 0.0, 0.0
    slide = np.zeros((2, 2))  # each sole's material slide under load over the step
    path = 0.0  # and the distance its centre of pressure's material point travelled, back and forth
    dt = rows[1]["t"] - rows[0]["t"] if len(rows) > 1 else 0.001
    slewed = -math.inf  # when a servo's target last moved at the servo's full speed
    for r in rows:
        if r["slewing"]:
            slewed = r["t"]
            out["slewing"] += 1
        down = [r["normal"][k] > 1e-3 for k in (0, 1)]
        if any(down[k] and not last_down[k] for k in (0, 1)):
            landed = r["t"]
        last_down = down
        if not any(down):
            c = "flight"
            if flight == 0.0:
                out["flights"] += 1
                out["flights after a slew"] += r["t"] - slewed < LANDING_S
            flight += dt
            longest = max(longest, flight)
            hop = max(hop, r["height"])
        else:
            flight = 0.0
            c = "landing" if r["t"] - landed < LANDING_S else "double" if all(down) else "single"
        out[c] += 1
        loaded = [r["normal"][k] > 0.05 * weight for k in (0, 1)]
        if any(loaded[k] and r["speed"][k] > SLIP_SPEED for k in (0, 1)):
            out[c + " slip"] += 1
        if any(loaded[k] and r["tangent"][k] >= 0.99 * body.mu * r["normal"][k] for k in (0, 1)):
            out[c + " cone"] += 1
        if np.max(r["torque"]) >= 0.999 * body.servo_torque:
            out[c + " torque"] += 1
        for k in (0, 1):
            if loaded[k]:
                slide[k] += r["velocity"][k] * dt
                path += float(np.linalg.norm(r["velocity"][k])) * dt
    out["longest flight ms"] = round(1000 * longest)
    out["hop mm"] = 1000 * hop
    out["slide mm"] = 1000 * float(np.max(np.linalg.norm(slide, axis=1)))
    out["path mm"] = 1000 * path
    return out


def study(policy: TilePolicy, timestep: float, changes: dict, steps: int, seed: int, start: float) -> dict:
    changes = dict(changes)
    noise = Noise(roll_velocity=changes.pop("rate_noise", Noise().roll_velocity))
    body = calibrated(**changes)
    walker = Walker3D(body, noise=noise, timestep=timestep)
    rng, state = np.random.default_rng(seed), State.crossing(start)
    totals, per_step, outcomes, walker_slips = Counter(), [], Counter(), 0
    with Recorder(walker) as recorder:
        for _ in range(steps):
            recorder.rows = []
            step, state = walker.step(state, policy, FLAT, rng)
            outcomes[step.outcome] += 1
            walker_slips += step.slips
            counts = classify(recorder.rows, body.mass * 9.81, body)
            per_step.append(counts)
            totals.update({k: v for k, v in counts.items() if k not in PER_STEP})
            if step.outcome != "crossed":
                state = State.crossing(start)
    return {"totals": totals, "steps": per_step, "outcomes": outcomes, "walker_slips": walker_slips,
            "timestep": timestep}


def learned_policy(path: Path) -> TilePolicy:
    for line in reversed(path.read_text().splitlines()):
        record = json.loads(line)
        if record.get("type") == "end":
            return TilePolicy.from_params(record["final"]["policy"])
    raise SystemExit(f"{path}: no end record (the run did not finish)")


def shares(result: dict) -> list[str]:
    t, ms = result["totals"], 1000 * result["timestep"]
    total = sum(t[c] for c in CLASSES)
    time_share = "/".join(f"{100 * t[c] / total:.0f}" for c in CLASSES)

    def where(kind: str) -> str:
        n = sum(t[f"{c} {kind}"] for c in CLASSES)
        if n == 0:
            return "0"
        return f"{n * ms / len(result['steps']):.0f} ms: " + "/".join(f"{100 * t[f'{c} {kind}'] / n:.0f}"
                                                                     for c in CLASSES)

    steps = result["steps"]
    flights = [s["longest flight ms"] for s in steps]
    slides = [s["slide mm"] for s in steps]
    paths = [s["path mm"] for s in steps]
    o = result["outcomes"]
    return [f"{o['crossed']}/{o['halted']}/{o['fell']}", time_share, where("slip"), where("cone"), where("torque"),
            f"{np.median(slides):.1f}, {np.max(slides):.1f} ({np.median(paths):.0f})",
            f"{sum(f > 0 for f in flights)}, {max(flights):.0f} ms, {max(s['hop mm'] for s in steps):.1f} mm",
            f"{t['slewing'] * ms / len(steps):.0f} ms, {100 * t['flights after a slew'] / max(1, t['flights']):.0f} %",
            f"{result['walker_slips'] / len(steps):.1f}"]


BANDS = ((-math.inf, 0.6), (0.6, 1.2), (1.2, math.inf))  # rad/s, the step's estimated start velocity


def from_logs(root: Path) -> None:
    """The runs' own records: their slips, zero-normal steps and falls by the velocity each step
    started at (a reset's, or the last crossing's)."""
    print("\nThe logged runs (results/biped/<recipe>/seed-*/log.jsonl), by each step's start velocity "
          "(below 0.6, 0.6 - 1.2, 1.2 rad/s and above):")
    print("| recipe | runs | steps | slip ticks | steps with zero normal force | falls |")
    print("|---|---|---|---|---|---|")
    for recipe in ("feedback", "flat", "passive"):
        logs = sorted((root / "results/biped" / recipe).glob("seed-*/log.jsonl"))
        steps = []
        for log in logs:
            for line in log.read_text().splitlines():
                record = json.loads(line)
                if record.get("type") == "trial":
                    steps.append(record["repeats"][0]["observations"])
        if not steps:
            continue

        def band(what) -> str:
            return " / ".join(str(sum(what(o) for o in steps if lo <= o["start_roll_velocity"] < hi))
                              for lo, hi in BANDS)

        print(f"| {recipe} | {len(logs)} | {band(lambda o: 1)} | {band(lambda o: o['slips'])} | "
              f"{band(lambda o: o['min_normal_n'] == 0.0)} | {band(lambda o: o['outcome'] == 'fell')} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--learned", type=Path, default=ROOT / "results/biped/flat/seed-1/log.jsonl")
    parser.add_argument("--variants", default="all", help="'all', 'base' (the as-built model only) "
                        "or 'none' (the logs only)")
    parser.add_argument("--start", type=float, nargs="+", default=[0.2, 0.8],
                        help="rad/s: the crossings the walks start from")
    args = parser.parse_args()
    controllers = [("hand-designed", BipedFeedback(BipedFeedbackConfig(), space=None).policy()),
                   (f"learned ({args.learned.parent.parent.name}/{args.learned.parent.name})",
                    learned_policy(args.learned)), ("w = 0", passive())]
    variants = VARIANTS if args.variants == "all" else VARIANTS[:1] if args.variants == "base" else ()
    began = time.perf_counter()
    print(f"{args.steps} steps each on flat ground, default noise, seed {args.seed}; time shares and where the "
          f"events fall are flight/landing/double/single, %")
    print("| controller | start, rad/s | model | crossed/halted/fell | time | slipping (a step; where) "
          "| at the friction cone | servo at its torque limit | net slide a step, median and max, mm (path) "
          "| steps with flight, longest, highest | servo target at full speed a step; flights within 30 ms of it "
          "| walker's slip ticks a step |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, policy in controllers:
        for start in args.start:
            for variant, timestep, changes in variants:
                row = shares(study(policy, timestep, changes, args.steps, args.seed, start))
                print(f"| {name} | {start:g} | {variant} | " + " | ".join(row) + " |", flush=True)
    print(f"({time.perf_counter() - began:.0f} s)")
    from_logs(ROOT)


if __name__ == "__main__":
    main()
