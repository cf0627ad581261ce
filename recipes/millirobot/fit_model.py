"""Fits the millirobot model's free parameters to what the paper measured of robots 1-3 (scipy
least squares), validates the fit by leave-one-out, and writes both to
gaitctl/systems/millirobot/calibration.json.

    python recipes/millirobot/fit_model.py        # from the repository root

The three replicas are fitted together: the design's shared parameters and each replica's
own (bending mode, magnetisation, magnetisation angle, foot friction ratio), to Table I with its stds, Fig. 2b's
shape, P_LR without the prior (through the mean of the best tenth of the grid, a statistic
the in-process learner check below compares with the learner itself) and two bounds on the
landscape (no optimum much above the robot's best measured stride; little walking backwards).
Then the sandpaper on the fitted robot 1 (Table II), then the trial-to-trial spread.

Leave-one-out: each Table I and Table II point is dropped, the fit redone from the full fit's
parameters, and the point predicted; with the held-out optimum's percentile in the refitted
robot's grid (all 203,520 points), beside the unfitted model and the mean of the other points.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.core.threads import single_threaded  # noqa: E402
from gaitctl.systems.millirobot import calibration as cal  # noqa: E402
from gaitctl.systems.millirobot import model  # noqa: E402

#: the design's parameters, one value for all three replicas, and their bounds
SHARED_BOUNDS = {
    "arch_gain": (0.3, 0.95), "roll_tilt": (0.2, 1.5),
    "tilt_width_deg": (5.0, 40.0), "sharpness": (0.5, 8.0), "lift_mt": (6.0, 30.0), "saturation_mt": (8.0, 20.0),
    "static_share": (0.0, 0.9),
}
#: what fabrication varies: the sheet's thickness and cure (its bending mode, w0 and zeta), the particles' loading and
#: magnetisation (m), the fold on the jig (the magnetisation angle alpha_m) and the laser-cut
#: feet's edges (their friction ratio mu_f / mu_b)
REPLICA_BOUNDS = {"natural_hz": (4.0, 40.0), "damping": (0.05, 1.0), "magnetisation": (0.75, 1.3),
                  "axis_deg": (25.0, 70.0), "foot_ratio": (0.5, 2.0)}
SURFACE_BOUNDS = {"sharpness_scale": (0.2, 2.0), "sink": (0.2, 1.0), "trap_hazard": (0.0, 3.0), "lift0": (0.05, 2.0)}
ROBOTS = (1, 2, 3)
FULL_EVALUATIONS = 60  # iterations of the full fit: each also costs one sweep per parameter (the Jacobian)
REFIT_EVALUATIONS = 10  # a leave-one-out refit starts from the full fit's parameters
P_LR_TOLERANCE = 0.15  # P_LR's residual unit, relative: the statistic tracks the learner to about this
BACKWARD_UNIT_MM = 0.02  # the backward-walking bound's residual unit
LEARNER_SEEDS = (1, 2, 3)
FULL_GRID_SAMPLES = cal.STATISTIC_SAMPLES  # the full grid's percentiles at 240 samples per period
SPACE_RECIPE = ROOT / "recipes" / "millirobot" / "no_prior_robot1.yaml"


def _shared_start() -> dict[str, float]:
    start = {k: float(np.mean([getattr(b, k) for b in model.UNFITTED.values()])) for k in SHARED_BOUNDS}
    return {**start, "static_share": 0.3}  # the unfitted 0 is the bound: the fit starts inside it


def _bounds() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    spans = list(SHARED_BOUNDS.values()) + [b for _ in ROBOTS for b in REPLICA_BOUNDS.values()]
    lo, hi = np.array(spans).T
    return lo, hi, hi - lo


def pack(shared: dict[str, float], replicas: dict[int, dict[str, float]]) -> np.ndarray:
    return np.array([shared[k] for k in SHARED_BOUNDS] + [replicas[r][k] for r in ROBOTS for k in REPLICA_BOUNDS])


def unpack(x: np.ndarray) -> tuple[dict[str, float], dict[int, dict[str, float]]]:
    """The parameter vector as the design's shared values and each replica's own."""
    shared = dict(zip(SHARED_BOUNDS, map(float, x[: len(SHARED_BOUNDS)])))
    rest = np.asarray(x[len(SHARED_BOUNDS):]).reshape(len(ROBOTS), len(REPLICA_BOUNDS))
    return shared, {r: dict(zip(REPLICA_BOUNDS, map(float, row))) for r, row in zip(ROBOTS, rest)}


def bodies_of(x: np.ndarray) -> dict[int, model.Body]:
    shared, replicas = unpack(x)
    return {r: replace(model.UNFITTED[r], **shared, **replicas[r]) for r in ROBOTS}


def body_residuals(points: list[cal.Point], x0: np.ndarray):
    """The weighted residuals of the joint fit to `points` (Table I points; any left out are
    neither residuals nor caps) and to everything else the paper measured of the smooth robots."""
    smooth = model.SURFACES["smooth"]
    grid = cal.statistic_grid()
    _, _, width = _bounds()
    points = list(points)
    caps = {r: min((1 + cal.TOLERANCE) * max(p.mean_mm for p in points if p.replica == r), 0.95 * 3.7)
            for r in ROBOTS}

    def residuals(x):
        bodies = bodies_of(x)
        terms = [(got - p.mean_mm) / np.hypot(p.std_mm, cal.MODEL_FLOOR * p.mean_mm)
                 for p, got in cal.point_residuals(bodies, {"smooth": smooth}, points)]
        for r in ROBOTS:
            land = cal.landscape(bodies[r], smooth, grid)
            target = cal.PAPER_P_LR[r][0]
            terms += [(land.learnt - target) / (P_LR_TOLERANCE * target), max(0.0, land.best - caps[r]) / 0.1,
                      land.backward / BACKWARD_UNIT_MM, *cal.shape_residuals(bodies[r])]
        return np.concatenate([terms, 0.05 * (x - x0) / width])

    return residuals


@single_threaded
def fit_bodies(points: list[cal.Point], start: np.ndarray, evaluations: int, x0: np.ndarray | None = None):
    """least_squares over the shared and per-replica parameters; returns its result."""
    lo, hi, width = _bounds()
    x0 = start if x0 is None else x0
    return least_squares(body_residuals(points, x0), np.clip(start, lo, hi), bounds=(lo, hi), x_scale=width,
                         diff_step=1e-3, max_nfev=evaluations, verbose=0)


def _surface_with(x) -> model.Surface:
    return replace(model.UNFITTED_ROUGH, **dict(zip(SURFACE_BOUNDS, map(float, x))))


def surface_residuals(body: model.Body, points: list[cal.Point], x0: np.ndarray):
    grid = cal.statistic_grid()
    width = np.array([hi - lo for lo, hi in SURFACE_BOUNDS.values()])
    cap = (1 + cal.TOLERANCE) * max(p.mean_mm for p in points)

    def residuals(x):
        surface = _surface_with(x)
        terms = [(got - p.mean_mm) / np.hypot(p.std_mm, cal.MODEL_FLOOR * p.mean_mm)
                 for p, got in cal.point_residuals({1: body}, {"rough": surface}, points)]
        beyond = max(0.0, cal.landscape(body, surface, grid).best - cap)
        return np.concatenate([terms, [beyond / 0.1], 0.05 * (x - x0) / width])

    return residuals


@single_threaded
def fit_surface(body: model.Body, points: list[cal.Point], start: np.ndarray, evaluations: int = 25):
    x0 = np.array([getattr(model.UNFITTED_ROUGH, k) for k in SURFACE_BOUNDS])
    lo, hi = np.array(list(SURFACE_BOUNDS.values())).T
    result = least_squares(surface_residuals(body, points, x0), np.clip(start, lo, hi), bounds=(lo, hi),
                           x_scale=hi - lo, diff_step=1e-3, max_nfev=evaluations, verbose=0)
    return result


def fit_spread(bodies, surfaces) -> float:
    """The trial-to-trial spread that, added to what the model already varies (posture, steps,
    camera), gives the paper's repeat stds: their root mean square, relative to each mean."""
    target = np.sqrt(np.mean([(p.std_mm / p.mean_mm) ** 2 for p in cal.POINTS]))
    inherent = np.sqrt(np.mean([(std / mean) ** 2 for _, mean, std in cal.simulated_repeats(bodies, surfaces, 0.0)]))
    return float(np.sqrt(max(0.0, target**2 - inherent**2)))


# -- the learner itself, in-process ---------------------------------------------------------------
def learner_p_lr(body: model.Body, replica: int, seeds=LEARNER_SEEDS) -> list[list[float]]:
    """The strides of the recipes' no-prior learner (paper mode, 20 experiments from the
    hand-tuned set) on this body, one list per seed. The robot's noise on seed s is the same
    for every body (common random numbers); the noise variance is the largest repeat variance
    of this body's simulated Fig. 2b sweep, as the recipes take it from theirs."""
    from gaitctl.core.recipe import load_recipe
    from gaitctl.core.trial import FinishedTrial, TrialStatus
    from gaitctl.optimisers.bayesian import BayesianConfig, BayesianOptimisation

    space = load_recipe(SPACE_RECIPE).space
    robot = cal.simulated_robot(replica)
    robot.body = body
    names = ("B_max", "f", "alpha1", "alpha2")
    sweep_rng = np.random.default_rng(np.random.SeedSequence([11, replica]))
    noise = max(float(np.var([robot.execute(dict(zip(names, (10, f, 30, 60))), sweep_rng).truth for _ in range(10)],
                             ddof=1)) for f in cal.FIG_2B_HZ)
    runs = []
    for seed in seeds:
        learner = BayesianOptimisation(BayesianConfig(mode="paper", noise_variance=noise,
                                                      initial=[dict(zip(names, cal.HAND_TUNED))]),
                                       space=space, seed=seed)
        strides = []
        for i in range(20):
            params = learner.ask(np.random.default_rng([seed, 0, i]))
            score = robot.execute(params, np.random.default_rng([seed, 1, i])).truth
            learner.tell(FinishedTrial(i, params, TrialStatus.COMPLETED, score))
            strides.append(score)
        runs.append(strides)
    return runs


def learner_check(fitted: dict[int, model.Body]) -> list[dict]:
    """Per model (fitted, unfitted) and robot: the P_LR statistic beside the learner's P_LR."""
    smooth = model.SURFACES["smooth"]
    rows = []
    for name, bodies in (("fitted", fitted), ("unfitted", model.UNFITTED)):
        for r in ROBOTS:
            strides = np.array(learner_p_lr(bodies[r], r))
            rows.append({"model": name, "robot": r, "seeds": list(LEARNER_SEEDS), "statistic_mm": round(cal.landscape(bodies[r], smooth).learnt, 3),
                         "learner_mm": round(float(strides.mean()), 3), "learner_std_mm": round(float(strides.std(ddof=1)), 3),
                         "learner_runs_mm": [round(float(s), 3) for s in strides.mean(axis=1)],
                         "paper_mm": cal.PAPER_P_LR[r][0], "paper_std_mm": cal.PAPER_P_LR_STD[r]})
    return rows


# -- leave-one-out ------------------------------------------------------------------------------
def full_grid() -> np.ndarray:
    from gaitctl.core.recipe import load_recipe

    return load_recipe(SPACE_RECIPE).space.grid()


def percentile(strides: np.ndarray, value: float) -> float:
    """Percent of the grid's points whose stride is below `value`."""
    return float(100 * np.mean(strides < value))


def loo_table_i(x_full: np.ndarray, x0: np.ndarray, grid: np.ndarray) -> list[dict]:
    smooth = model.SURFACES["smooth"]
    rows = []
    for k, held in enumerate(cal.TABLE_I):
        kept = [p for i, p in enumerate(cal.TABLE_I) if i != k]
        result = fit_bodies(kept, x_full, REFIT_EVALUATIONS, x0=x0)
        body = bodies_of(result.x)[held.replica]
        predicted = float(cal.mean_stride(body, smooth, [held.theta])[0])
        strides = cal.mean_stride(body, smooth, grid, samples=FULL_GRID_SAMPLES)
        unfitted = float(cal.mean_stride(model.UNFITTED[held.replica], smooth, [held.theta])[0])
        rows.append({"point": held.label, "paper_mm": held.mean_mm, "held_out_mm": round(predicted, 3),
                     "percentile": round(percentile(strides, predicted), 1),
                     "unfitted_mm": round(unfitted, 3), "others_mean_mm": round(float(np.mean([p.mean_mm for p in kept])), 3),
                     "x": [round(float(v), 6) for v in result.x]})
        print("loo", rows[-1]["point"], rows[-1]["held_out_mm"], rows[-1]["percentile"], flush=True)
    return rows


def loo_table_ii(body: model.Body, x_surface: np.ndarray, grid: np.ndarray) -> list[dict]:
    rows = []
    for k, held in enumerate(cal.TABLE_II):
        kept = [p for i, p in enumerate(cal.TABLE_II) if i != k]
        result = fit_surface(body, kept, x_surface, evaluations=REFIT_EVALUATIONS)
        surface = _surface_with(result.x)
        predicted = float(cal.mean_stride(body, surface, [held.theta])[0])
        strides = cal.mean_stride(body, surface, grid, samples=FULL_GRID_SAMPLES)
        unfitted = float(cal.mean_stride(model.UNFITTED[1], model.UNFITTED_ROUGH, [held.theta])[0])
        rows.append({"point": held.label, "paper_mm": held.mean_mm, "held_out_mm": round(predicted, 3),
                     "percentile": round(percentile(strides, predicted), 1), "unfitted_mm": round(unfitted, 3),
                     "others_mean_mm": round(float(np.mean([p.mean_mm for p in kept])), 3),
                     "x": [round(float(v), 6) for v in result.x]})
        print("loo", rows[-1]["point"], rows[-1]["held_out_mm"], rows[-1]["percentile"], flush=True)
    return rows


# -- what the data cannot decide --------------------------------------------------------------------
def identifiability(result, points: list[cal.Point]) -> list[dict]:
    """Each parameter's 1-sigma range from the fit's Jacobian (data residuals only, Gauss-Newton),
    as a fraction of its bounds; for one wider than half its bounds, the spread of the Table I
    predictions and P_LR statistics as it moves across its bounds (the others held)."""
    n_reg = result.x.size
    jac = result.jac[:-n_reg]
    lo, hi, width = _bounds()
    cov = np.linalg.pinv(jac.T @ jac)
    sigma = np.sqrt(np.clip(np.diag(cov), 0, None))
    names = list(SHARED_BOUNDS) + [f"{k}, robot {r}" for r in ROBOTS for k in REPLICA_BOUNDS]
    rows = []
    smooth = model.SURFACES["smooth"]
    for i, name in enumerate(names):
        row = {"parameter": name, "value": round(float(result.x[i]), 4), "sigma": round(float(sigma[i]), 4),
               "of_bounds": round(float(sigma[i] / width[i]), 3)}
        if sigma[i] > 0.5 * width[i]:
            ends = []
            for v in (lo[i], hi[i]):
                x = result.x.copy()
                x[i] = v
                bodies = bodies_of(x)
                ends.append([got for _, got in cal.point_residuals(bodies, {"smooth": smooth}, points)]
                            + [cal.landscape(bodies[r], smooth).learnt for r in ROBOTS])
            ends = np.array(ends)
            row["spread_mm"] = [round(float(v), 3) for v in np.abs(ends[1] - ends[0])]
        rows.append(row)
    return rows


def main() -> None:
    started = time.time()
    shared0 = _shared_start()
    replicas0 = {r: {k: getattr(model.UNFITTED[r], k) for k in REPLICA_BOUNDS} for r in ROBOTS}
    x0 = pack(shared0, replicas0)
    result = fit_bodies(cal.TABLE_I, x0, FULL_EVALUATIONS)
    shared, replicas = unpack(result.x)
    bodies = bodies_of(result.x)
    print("shared", {k: round(v, 3) for k, v in shared.items()}, flush=True)
    print("replicas", {r: {k: round(v, 3) for k, v in p.items()} for r, p in replicas.items()}, flush=True)
    x_surface0 = np.array([getattr(model.UNFITTED_ROUGH, k) for k in SURFACE_BOUNDS])
    rough = _surface_with(fit_surface(bodies[1], cal.TABLE_II, x_surface0).x)
    print("rough", {k: round(getattr(rough, k), 3) for k in SURFACE_BOUNDS}, f"{time.time() - started:.0f} s", flush=True)
    surfaces = {"smooth": model.SURFACES["smooth"], "rough": rough}
    spread = fit_spread(bodies, surfaces)
    stds = cal.simulated_repeats(bodies, surfaces, spread)
    smooth = model.SURFACES["smooth"]
    fitted = {
        "shared": shared,
        "replicas": {str(r): p for r, p in replicas.items()},
        "surfaces": {"rough": {k: getattr(rough, k) for k in SURFACE_BOUNDS}},
        "trial_spread": spread,
        "residuals": [{"point": p.label, "paper_mm": p.mean_mm, "model_mm": round(got, 3),
                       "relative": round(got / p.mean_mm - 1, 3), "paper_std_mm": p.std_mm,
                       "measured_mm": round(mean, 3), "measured_std_mm": round(std, 3)}
                      for (p, got), (_, mean, std) in zip(cal.point_residuals(bodies, surfaces), stds)],
        "fig_2b": {str(r): [round(v, 3) for v in cal.fig_2b(b)] for r, b in bodies.items()},
        "landscape": {str(r): {k: round(v, 3) for k, v in vars(cal.landscape(b, smooth)).items()}
                      for r, b in bodies.items()},
        "identifiability": identifiability(result, cal.TABLE_I),
    }
    print("fitted", f"{time.time() - started:.0f} s", flush=True)
    fitted["learner_check"] = learner_check(bodies)
    print("learner", fitted["learner_check"], f"{time.time() - started:.0f} s", flush=True)
    grid = full_grid()
    fitted["loo"] = loo_table_i(result.x, x0, grid) + loo_table_ii(bodies[1], np.array(list(fitted["surfaces"]["rough"].values())), grid)
    for row in fitted["residuals"]:
        print(row, flush=True)
    out = model.CALIBRATION
    out.write_text(json.dumps(fitted, indent=1) + "\n")
    print("wrote", out, f"{time.time() - started:.0f} s")


if __name__ == "__main__":
    main()
