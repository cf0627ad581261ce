"""Fits the MuJoCo QuadraTot's free parameters to the real robot's logs and writes them, with
the agreement reached, to gaitctl/systems/quadratot/calibration.json.

    python recipes/quadratot/fit_model.py        # from the repository root; about 20 min on 2 cores

The points are the robot's 200 random-search gaits and its explore sweeps around vectors
(a) and (b) (gaitctl/systems/quadratot/calibration.py). The residuals are the random-search speed
quantiles on a log scale, one minus the gait-by-gait rank correlation, and one minus each
sweep's correlation weighted by one half (ten sweeps against one distribution). The two servo mountings (which way a rising position turns the inner and
the outer joint) are discrete: each of the four is tried first at the unfitted geometry; the
best then gets a scrambled Sobol design over the continuous parameters and a Nelder-Mead
polish from its best point. Nelder-Mead rather than least squares: each residual is a
quantile or a correlation over walks whose contacts make it piecewise constant in the
parameters, so finite-difference Jacobians are zero or noise.
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.systems.quadratot import calibration as cal  # noqa: E402
from gaitctl.systems.quadratot.simulator import CALIBRATION, Body  # noqa: E402

LOGS = ROOT / "tests" / "data" / "quadratot_logs"
#: the continuous free parameters and their physical bounds
BOUNDS = {"tilt": (0.1, 0.9), "kp": (3.0, 30.0), "shank_m": (0.07, 0.15)}
SOBOL_POINTS = 16
POLISH_EVALUATIONS = 16


def _walk_chunk(job):
    params, body, first_seed = job
    return cal.simulate(params, body, first_seed)


class Objective:
    """The sum of squared residuals of one body, its walks spread over a pool of processes."""

    def __init__(self, real: cal.RealData, pool: ProcessPoolExecutor, workers: int):
        self.real, self.pool, self.workers, self.log = real, pool, workers, []

    def _speeds(self, body: Body):
        jobs, owners = [], []
        for key, params, first in cal.walk_groups(self.real):
            for part in np.array_split(np.arange(len(params)), max(1, self.workers * len(params) // 100)):
                if len(part):
                    jobs.append(([params[i] for i in part], body, first + int(part[0])))
                    owners.append(key)
        speeds: dict[str, list] = {}
        for key, result in zip(owners, self.pool.map(_walk_chunk, jobs)):
            speeds.setdefault(key, []).extend(result)
        return np.array(speeds.pop("random")), {k: np.array(v) for k, v in speeds.items()}

    def agreement(self, body: Body) -> tuple[cal.Agreement, np.ndarray]:
        random_sim, sweep_sim = self._speeds(body)
        return cal.agreement(self.real, random_sim, sweep_sim), random_sim

    def __call__(self, body: Body) -> float:
        found, _ = self.agreement(body)
        cost = float(np.sum(found.residuals() ** 2))
        self.log.append((cost, body))
        print(f"  cost {cost:.4f}  {asdict(body)}  median {found.sim_quantiles[1]:.2f}  rho {found.random_spearman:.2f}",
              flush=True)
        return cost


def _body(base: Body, unit: np.ndarray) -> Body:
    lo, hi = np.array(list(BOUNDS.values())).T
    return replace(base, **dict(zip(BOUNDS, map(float, lo + np.clip(unit, 0, 1) * (hi - lo)))))


def main() -> None:
    real = cal.read_real(LOGS)
    workers = 2
    with ProcessPoolExecutor(workers) as pool:
        objective = Objective(real, pool, workers)
        print("servo mountings at the unfitted geometry")
        mountings = [Body(inner_sign=i, outer_sign=o) for i in (1.0, -1.0) for o in (1.0, -1.0)]
        base = min(mountings, key=objective)
        print(f"Sobol design over {list(BOUNDS)}")
        design = qmc.Sobol(len(BOUNDS), scramble=True, seed=0).random(SOBOL_POINTS)
        costs = [objective(_body(base, u)) for u in design]
        start = design[int(np.argmin(costs))]
        print("Nelder-Mead polish")
        minimize(lambda u: objective(_body(base, u)), start, method="Nelder-Mead",
                 options={"maxfev": POLISH_EVALUATIONS, "initial_simplex": start + np.vstack([np.zeros(len(BOUNDS)), 0.1 * np.eye(len(BOUNDS))]) * np.where(start > 0.5, -1, 1)})
        cost, best = min(objective.log, key=lambda entry: entry[0])
        found, random_sim = objective.agreement(best)
    unfitted = [c for c, b in objective.log if b == Body()][0]
    CALIBRATION.write_text(json.dumps({
        "body": asdict(best),
        "cost": cost, "unfitted_cost": unfitted, "evaluations": len(objective.log),
        "agreement": asdict(found), "residuals": found.residuals().tolist(),
        "random_sim": random_sim.tolist(),
    }, indent=1) + "\n")
    print(f"wrote {CALIBRATION.relative_to(ROOT)}: cost {cost:.4f} (unfitted {unfitted:.4f}), {asdict(best)}")


if __name__ == "__main__":
    main()
