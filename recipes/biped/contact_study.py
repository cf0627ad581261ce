"""Where in a step the 3-D biped's soles slip, leave the floor and saturate the servos, read at
every physics step instead of once a control period, and how that moves with the physics
timestep, the contact's softness and the friction coefficient. Writes its tables into
docs/biped.md's generated section "contact", with the witness of the runs it reads
(recipes/biped/witness_contact.json) and the first steps of one walk (contact_study.json), which
tests/test_biped_contact_study.py walks again.

    python recipes/biped/contact_study.py [--steps 40]      # from the repository root

Controllers: the hand-designed law (feedback.yaml's), the learned policy of
results/biped/flat/seed-1 (the `final` policy of its log's `end` record) and w = 0, each walking
`--steps` return-map steps on flat ground with the default noise from a crossing at 0.2 and at
0.8 rad/s (again from there after a halt or a fall; the resets place the robot at 0.1 - 1.4
rad/s), on the model as built and with one thing changed at a time; beside them, the final
policies of seeds 2, 5 and 9 from 0.8 rad/s on the model as built. Each physics step is classed by what the soles do: `flight` (neither sole touches),
`landing` (within 30 ms of a sole touching down), `double` (both down), `single` (one down). Per
class: the share of the steps' time, and of the milliseconds on which a sole carrying 5 % of the
weight slid (the material point at its centre of pressure faster than the walker's 5 mm/s), was
at the friction cone (|F_t|/N >= 0.99 mu) or an ankle servo at its torque limit; the net slide is
the vector sum of that material point's motion over the step, its path the distance it travelled.
Then the logged runs' slips, zero-normal steps and falls by the velocity each step started at.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
from collections import Counter
from datetime import date
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.apps import witness  # noqa: E402
from gaitctl.report.docsections import load_average, machine, replace_section, section_body  # noqa: E402
from gaitctl.report.render import markdown_table  # noqa: E402
from gaitctl.systems.biped.body3d import calibrated  # noqa: E402
from gaitctl.systems.biped.feedback import BipedFeedback, BipedFeedbackConfig  # noqa: E402
from gaitctl.systems.biped.model import FLAT  # noqa: E402
from gaitctl.systems.biped.tiles import TilePolicy, passive  # noqa: E402
from gaitctl.systems.biped.walker import CONTROL_PERIOD, Noise, State  # noqa: E402
from gaitctl.systems.biped.walker3d import SLIP_SPEED, Walker3D  # noqa: E402

SCRIPT = "recipes/biped/contact_study.py"
CHECK = ROOT / "recipes" / "biped" / "contact_study.json"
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
    totals, per_step, outcomes, walker_slips, walked = Counter(), [], Counter(), 0, []
    with Recorder(walker) as recorder:
        for _ in range(steps):
            recorder.rows = []
            step, state = walker.step(state, policy, FLAT, rng)
            outcomes[step.outcome] += 1
            walker_slips += step.slips
            walked.append([step.outcome, step.slips])
            counts = classify(recorder.rows, body.mass * 9.81, body)
            per_step.append(counts)
            totals.update({k: v for k, v in counts.items() if k not in PER_STEP})
            if step.outcome != "crossed":
                state = State.crossing(start)
    return {"totals": totals, "steps": per_step, "outcomes": outcomes, "walker_slips": walker_slips,
            "timestep": timestep, "walked": walked}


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
RECIPES = ("feedback", "flat", "passive")
LEARNED = "results/biped/flat/seed-1"  # the learned policy walked on every variant
OTHER_LEARNED = ("results/biped/flat/seed-2", "results/biped/flat/seed-5", "results/biped/flat/seed-9")
OTHER_START = 0.8  # rad/s: where the learned policies act (from 0.2 rad/s they hardly do)
#: the walk whose first steps contact_study.json keeps: the hand-designed law from 0.2 rad/s on the
#: model as built, whose steps hop, slip and saturate the servos (every figure a row counts)
CHECKED = {"controller": "hand-designed", "start": 0.2, "variant": VARIANTS[0][0], "steps": 3}
COLUMNS = ("controller", "start, rad/s", "model", "crossed/halted/fell", "time", "slipping (a step; where)",
           "at the friction cone", "servo at its torque limit", "net slide a step, median and max, mm (path)",
           "steps with flight, longest, highest", "servo target at full speed a step; flights within 30 ms of it",
           "walker's slip ticks a step")


def from_logs(root: Path) -> dict[str, dict]:
    """The runs' own records: their slips, zero-normal steps and falls by the velocity each step
    started at (a reset's, or the last crossing's), in each of BANDS."""
    out = {}
    for recipe in RECIPES:
        logs = sorted((root / "results/biped" / recipe).glob("seed-*/log.jsonl"))
        steps = [record["repeats"][0]["observations"] for log in logs for line in log.read_text().splitlines()
                 if (record := json.loads(line)).get("type") == "trial"]
        if not steps:
            raise SystemExit(f"{root / 'results/biped' / recipe}: no logged runs; run bash recipes/biped/reproduce.sh")

        def band(what) -> list[int]:
            return [int(sum(what(o) for o in steps if lo <= o["start_roll_velocity"] < hi)) for lo, hi in BANDS]

        out[recipe] = {"runs": len(logs), "steps": band(lambda o: 1), "slips": band(lambda o: o["slips"]),
                       "zero normal": band(lambda o: o["min_normal_n"] == 0.0),
                       "falls": band(lambda o: o["outcome"] == "fell")}
    return out


def _table(header, rows) -> str:
    return "\n".join(markdown_table(header, rows))


def _share(part: int, whole: int) -> str:
    return f"{100 * part / whole:.0f} % ({part:,} of {whole:,})" if whole else "none (0 of 0)"


def largest_jump(policy: TilePolicy) -> float:
    """rad: the largest change of command between two neighbouring tiles."""
    w = np.reshape(policy.weights, (policy.roll.tiles, policy.velocity.tiles))
    return float(max(np.abs(np.diff(w, axis=0)).max(), np.abs(np.diff(w, axis=1)).max()))


def findings(walks: dict[tuple, dict], logs: dict[str, dict], steps: int, learned: dict[str, TilePolicy]) -> list[str]:
    """The figures the page's prose rests on, from the walks ({(controller, start, variant):
    result}), the logs and the learned policies ({name: policy})."""
    built, half = VARIANTS[0][0], VARIANTS[6][0]

    def hops(result) -> int:
        return sum(s["longest flight ms"] > 0 for s in result["steps"])

    full_speed = [r for (_, _, variant), r in walks.items() if variant != half and hops(r) >= steps // 2]
    longest = [max(s["longest flight ms"] for s in r["steps"]) for r in full_speed]
    after = [100 * r["totals"]["flights after a slew"] / r["totals"]["flights"] for r in full_speed]
    lines = []
    if full_speed:
        lines.append(f"Walks in which half the steps or more have a flight, the servo at full speed: {len(full_speed)}; "
                     f"their longest flights {min(longest):.0f} - {max(longest):.0f} ms, at most "
                     f"{max(s['hop mm'] for r in full_speed for s in r['steps']):.1f} mm high; "
                     f"{min(after):.0f} - {max(after):.0f} % of their flights within 30 ms of a servo target moving "
                     f"at full speed.")
    halved = [f"{name} from {start:g} rad/s {hops(walks[name, start, built])} as built, "
              f"{hops(walks[name, start, half])} at half speed"
              for (name, start, variant) in walks if variant == built and (name, start, half) in walks
              and hops(walks[name, start, built])]
    if halved:
        lines.append(f"Steps of {steps} with a flight: " + "; ".join(halved) + ".")
    lines.append("The largest change of command between neighbouring tiles: " + "; ".join(
        f"{name} {largest_jump(policy):.2f} rad" for name, policy in learned.items())
        + f"; the servo's target moves {calibrated().servo_speed * CONTROL_PERIOD:.3f} rad in a control period.")
    for recipe, figures in logs.items():
        lines.append(f"Logged runs of `{recipe}.yaml`: steps started below 0.6 rad/s are "
                     f"{_share(figures['steps'][0], sum(figures['steps']))} of the steps, "
                     f"{_share(figures['slips'][0], sum(figures['slips']))} of the slip ticks and "
                     f"{_share(figures['zero normal'][0], sum(figures['zero normal']))} of the steps with zero "
                     f"normal force; steps started at 1.2 rad/s or more "
                     f"{_share(figures['falls'][2], sum(figures['falls']))} of the falls.")
    return lines


def section(walks: dict[tuple, dict], logs: dict[str, dict], steps: int, seed: int, elapsed: float,
            learned: dict[str, TilePolicy]) -> str:
    head = (f"Computed {date.today().isoformat()} by `python {SCRIPT}` on {machine()} in {elapsed:.0f} s, "
            f"{load_average()} when the tables were written; {steps} steps a walk on flat ground, the "
            f"default noise, seed {seed}. Time shares and where each event falls are flight / landing / double "
            f"/ single, %.")
    rows = [[name, f"{start:g}", variant, *shares(result)] for (name, start, variant), result in walks.items()]
    by_start = ["| recipe | runs | steps | slip ticks | steps with zero normal force | falls |", "|---|---|---|---|---|---|"]
    by_start += [f"| {recipe} | {f['runs']} | " + " | ".join(" / ".join(str(n) for n in f[key])
                                                              for key in ("steps", "slips", "zero normal", "falls")) + " |"
                 for recipe, f in logs.items()]
    return "\n\n".join([head, "#### Every physics step of the walks", _table(COLUMNS, rows),
                         "#### The logged runs (results/biped/<recipe>/seed-*/log.jsonl), by each step's start "
                         "velocity: below 0.6, 0.6 - 1.2, 1.2 rad/s and above", "\n".join(by_start),
                         "#### What the prose rests on", "\n".join(f"- {line}" for line in findings(walks, logs, steps, learned))])


def _label(run: str) -> str:
    return f"learned ({Path(run).parent.name}/{Path(run).name})"


def learned_policies(root: Path = ROOT) -> dict[str, TilePolicy]:
    return {_label(run): learned_policy(root / run / "log.jsonl") for run in (LEARNED, *OTHER_LEARNED)}


def walk_all(steps: int, seed: int, learned: dict[str, TilePolicy]) -> dict[tuple, dict]:
    hand = BipedFeedback(BipedFeedbackConfig(), space=None).policy()
    controllers = [("hand-designed", hand), (_label(LEARNED), learned[_label(LEARNED)]), ("w = 0", passive())]
    walks = {}
    for name, policy in controllers:
        for start in (0.2, 0.8):
            for variant, timestep, changes in VARIANTS:
                walks[name, start, variant] = study(policy, timestep, changes, steps, seed, start)
                print(f"{name} from {start:g} rad/s, {variant}: {walks[name, start, variant]['outcomes']}", flush=True)
    for run in OTHER_LEARNED:
        variant, timestep, changes = VARIANTS[0]
        walks[_label(run), OTHER_START, variant] = study(learned[_label(run)], timestep, changes, steps, seed,
                                                         OTHER_START)
    return walks


def checked_walk(seed: int) -> dict:
    """CHECKED's walk cut to its first steps: each step's outcome and walker's slips, and its counts."""
    variant = next(v for v in VARIANTS if v[0] == CHECKED["variant"])
    result = study(BipedFeedback(BipedFeedbackConfig(), space=None).policy(), variant[1], variant[2],
                   CHECKED["steps"], seed, CHECKED["start"])
    return {"walked": result["walked"], "counts": [dict(sorted(s.items())) for s in result["steps"]]}


def main(root: Path = ROOT) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    began = time.perf_counter()
    learned = learned_policies(root)
    walks = walk_all(args.steps, args.seed, learned)
    elapsed = time.perf_counter() - began
    doc = root / "docs" / "biped.md"
    replace_section(doc, "contact", section(walks, from_logs(root), args.steps, args.seed, elapsed, learned),
                    SCRIPT)
    # the checked walk's first steps as the full walk took them: a walk begun again must take the same
    first, cut = walks[CHECKED["controller"], CHECKED["start"], CHECKED["variant"]], CHECKED["steps"]
    check = {**CHECKED, "seed": args.seed, "walked": first["walked"][:cut],
             "counts": [dict(sorted(s.items())) for s in first["steps"][:cut]],
             "section_sha256": hashlib.sha256(section_body(doc, "contact", SCRIPT).encode()).hexdigest()}
    CHECK.write_text(json.dumps(check, indent=1) + "\n")
    witness.write(root / "recipes" / "biped" / "witness_contact.json", doc, ["contact"], SCRIPT,
                  {root / f"results/biped/{name}/seed-1": {"recipe": f"recipes/biped/{name}.yaml", "seed": 1}
                   for name in RECIPES}, root)
    print(f"updated {doc} in {elapsed:.0f} s")


if __name__ == "__main__":
    main()
