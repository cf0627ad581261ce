"""Regenerates the generated sections of docs/millirobot.md: from
gaitctl/systems/millirobot/calibration.json the calibration points, the fitted parameters
(shared and per replica), the sandpaper's, what the data cannot decide, the leave-one-out
validation and the coarse sweep; and, when recipes/millirobot/reproduce.sh has run, the P_LR
gains of both signal-variance readings with the evidence (GP log marginal likelihood) each
has on the prior-generation data, and the acceptance targets met or not. Copies the
report's Fig. 2b, Fig. 4 and Fig. 7 next to it, and writes the reproduction's witness
(recipes/millirobot/witness.json, gaitctl/apps/witness.py).

    python recipes/millirobot/update_docs.py      # from the repository root
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.apps import witness  # noqa: E402
from gaitctl.report.docsections import replace_section  # noqa: E402
from gaitctl.systems.millirobot import calibration  # noqa: E402
from gaitctl.systems.millirobot.model import CALIBRATION  # noqa: E402

DOC = ROOT / "docs" / "millirobot.md"
SCRIPT = "recipes/millirobot/update_docs.py"
#: the runs tests/test_reproduction_witness.py makes again (the hand-tuned start and the GP's
#: first proposal, with the frequency sweep each reads): the first and the third replica
WITNESSED = {ROOT / f"results/millirobot/no-prior/robot{robot}/seed-1":
             {"recipe": f"recipes/millirobot/no_prior_robot{robot}.yaml", "seed": 1} for robot in (1, 3)}
READINGS = {"variance 1.85 mm² (the text)": ("results/millirobot", 1.85),
            "sigma_f = 1.85 mm, variance 3.42 mm² (the reason given)": ("results/millirobot-sigma-f", 1.85**2)}
#: the acceptance targets the docs state, and the run folder the P_LR targets are read from
TOP_FRACTION, TOP_COUNT, LOO_ERROR, P_LR_WITHIN, GAIN_INTERVALS = 10, 5, 20, 25, 2
SYMBOLS = {"natural_hz": "bending mode w0 (Hz)", "damping": "zeta", "magnetisation": "m", "axis_deg": "alpha_m (deg)",
           "arch_gain": "arch gain a", "foot_ratio": "mu_f / mu_b", "roll_tilt": "p_roll", "tilt_width_deg": "w_p (deg)",
           "sharpness": "q0", "lift_mt": "B_lift (mT)", "saturation_mt": "B_sat (mT)", "static_share": "d0",
           "sharpness_scale": "q scale", "sink": "sink", "trap_hazard": "h", "lift0": "lift0"}


def _row(cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |\n"


def _head(*names) -> str:
    return _row(names) + _row(["---"] * len(names))


def _g(v: float) -> str:
    return f"{v:.3g}"


def calibration_table(fitted: dict) -> str:
    points = {p.label: p for p in calibration.POINTS}
    out = [_head("calibration point", "theta (B_max, f, alpha1, alpha2)", "paper S (mm)", "simulator, noise-free (mm)",
                 "residual", "simulated robot, 40 trials (mm)", "its residual")]
    for r in fitted["residuals"]:
        p = points[r["point"]]
        out.append(_row([p.label, ", ".join(f"{v:g}" for v in p.theta), f"{p.mean_mm:.2f} ± {p.std_mm:.2f}",
                         f"{r['model_mm']:.2f}", f"{100 * r['relative']:+.1f} %",
                         f"{r['measured_mm']:.2f} ± {r['measured_std_mm']:.2f}",
                         f"{100 * (r['measured_mm'] / p.mean_mm - 1):+.1f} %"]))
    out.append("\nP_LR without the prior, through its statistic (the mean noise-free stride of the best "
               f"{100 * calibration.LEARNT_FRACTION:.0f} % of the statistic grid), with the grid's best stride and "
               "its mean backward stride (mm; forward points count 0):\n\n")
    out.append(_head("robot", "paper P_LR (mm)", "statistic (mm)", "residual", "grid's best (mm)",
                     "best Table I (mm)", "mean backward (mm)"))
    for robot, land in fitted["landscape"].items():
        paper = calibration.PAPER_P_LR[int(robot)][0]
        best = max(p.mean_mm for p in calibration.TABLE_I if p.replica == int(robot))
        out.append(_row([f"robot {robot}", f"{paper:.2f}", f"{land['learnt']:.2f}", f"{100 * (land['learnt'] / paper - 1):+.0f} %",
                         f"{land['best']:.2f}", f"{best:.2f}", f"{land['backward']:.3f}"]))
    out.append("\nThe statistic beside the learner itself (the recipes' no-prior learner run in-process by the fit "
               "script, seeds " + ", ".join(str(s) for s in fitted["learner_check"][0]["seeds"]) +
               ", common random numbers; P_LR and the std of its 60 strides, mm):\n\n")
    out.append(_head("model", "robot", "statistic", "learner P_LR", "learner's runs", "learner std", "paper P_LR ± std"))
    for row in fitted["learner_check"]:
        out.append(_row([row["model"], f"robot {row['robot']}", f"{row['statistic_mm']:.2f}", f"{row['learner_mm']:.2f}",
                         ", ".join(f"{v:.2f}" for v in row["learner_runs_mm"]), f"{row['learner_std_mm']:.2f}",
                         f"{row['paper_mm']:.2f} ± {row['paper_std_mm']:.2f}"]))
    out.append("\nFig. 2b at the hand-tuned field (10 mT, 30°, 60°), noise-free simulator S (mm) against f (Hz):\n\n")
    out.append(_head("robot", *(f"{f:g}" for f in calibration.FIG_2B_HZ)))
    for robot, curve in fitted["fig_2b"].items():
        out.append(_row([robot, *(f"{v:.2f}" for v in curve)]))
    return "".join(out)


def parameters_table(fitted: dict) -> str:
    shared, replicas = fitted["shared"], fitted["replicas"]
    names = list(next(iter(replicas.values())))
    out = ["Each replica's own:\n\n", _head("replica", *(SYMBOLS[n] for n in names))]
    for robot, values in replicas.items():
        out.append(_row([f"robot {robot}", *(_g(values[n]) for n in names)]))
    out += ["\nShared by the three (the design's):\n\n", _head(*(SYMBOLS[n] for n in shared)),
            _row([_g(v) for v in shared.values()])]
    rough = fitted["surfaces"]["rough"]
    out += ["\nSandpaper:\n\n", _head(*(SYMBOLS[n] for n in rough)), _row([_g(v) for v in rough.values()])]
    out.append(f"\nTrial-to-trial spread of the whole stride (lognormal sigma): {fitted['trial_spread']:.3f}.\n")
    return "".join(out)


def identifiability_table(fitted: dict) -> str:
    labels = [p.label.removeprefix("Table I, ") for p in calibration.TABLE_I] + [f"P_LR statistic, robot {r}" for r in (1, 2, 3)]
    out = [_head("parameter", "fitted", "1-sigma from the data", "of its bounds")]
    loose = []
    for row in fitted["identifiability"]:
        out.append(_row([row["parameter"], _g(row["value"]), _g(row["sigma"]), f"{100 * row['of_bounds']:.0f} %"]))
        if "spread_mm" in row:
            loose.append(row)
    if loose:
        out.append("\nParameters the data do not decide (1-sigma wider than half their bounds): how far each "
                   "prediction moves between the two ends of the parameter's bounds, the others held (mm):\n\n")
        out.append(_head("parameter", *labels))
        for row in loose:
            out.append(_row([row["parameter"], *(f"{v:.2f}" for v in row["spread_mm"])]))
    else:
        out.append("\nEvery parameter's 1-sigma is within half its bounds.\n")
    return "".join(out)


def loo_summary(fitted: dict) -> dict:
    rows = [r for r in fitted["loo"] if r["point"].startswith("Table I,")]
    error = [abs(r["held_out_mm"] / r["paper_mm"] - 1) for r in rows]
    return {"top": sum(r["percentile"] >= 100 - TOP_FRACTION for r in rows), "n": len(rows),
            "error": 100 * float(np.mean(error)),
            "unfitted": 100 * float(np.mean([abs(r["unfitted_mm"] / r["paper_mm"] - 1) for r in rows])),
            "others": 100 * float(np.mean([abs(r["others_mean_mm"] / r["paper_mm"] - 1) for r in rows]))}


def full_grid_size() -> int:
    """The points of the grid the leave-one-out's percentiles are taken over: the recipes'
    space (fit_model.full_grid)."""
    from gaitctl.core.recipe import load_recipe

    return len(load_recipe(ROOT / "recipes" / "millirobot" / "no_prior_robot1.yaml").space.grid())


def loo_table(fitted: dict) -> str:
    out = [f"The percentile is that of the held-out optimum's predicted stride among all {full_grid_size():,} points "
           f"of the refitted robot's grid (strides at {calibration.STATISTIC_SAMPLES} samples per period).\n\n",
           _head("held-out point", "paper S (mm)", "held out: predicted (mm)", "error", "percentile in its grid",
                 "unfitted model (mm)", "error", "mean of the others (mm)", "error")]
    for r in fitted["loo"]:
        p = r["paper_mm"]
        out.append(_row([r["point"], f"{p:.2f}", f"{r['held_out_mm']:.2f}", f"{100 * (r['held_out_mm'] / p - 1):+.0f} %",
                         f"{r['percentile']:.1f}", f"{r['unfitted_mm']:.2f}", f"{100 * (r['unfitted_mm'] / p - 1):+.0f} %",
                         f"{r['others_mean_mm']:.2f}", f"{100 * (r['others_mean_mm'] / p - 1):+.0f} %"]))
    s = loo_summary(fitted)
    out.append(f"\nTable I: mean |error| of the held-out strides {s['error']:.0f} % (unfitted model {s['unfitted']:.0f} %, "
               f"mean of the other five {s['others']:.0f} %); {s['top']} of {s['n']} held-out optima in the top "
               f"{TOP_FRACTION} % of their refitted robot's grid.\n")
    return "".join(out)


def coarse_sweep() -> str:
    def levels(grid: dict) -> str:
        return "; ".join(f"{name} {', '.join(f'{v:g}' for v in values)}" for name, values in grid.items())
    return (f"- the coarse sweep (`calibration.COARSE`, {len(calibration.coarse_grid())} points with alpha2 - alpha1 >= 3): "
            f"{levels(calibration.COARSE)};\n"
            f"- the statistic grid (`calibration.STATISTIC_GRID`, {len(calibration.statistic_grid())} points, "
            f"{calibration.STATISTIC_SAMPLES} samples per period): {levels(calibration.STATISTIC_GRID)}.\n")


def evidence(signal_variance: float) -> float | None:
    """Log marginal likelihood of the prior generation's data under the paper's GP (fixed
    hyperparameters) with this signal variance: which reading the data support better."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    from gaitctl.runs.sources import read_run

    run_dir = ROOT / "results/millirobot/prior-generation/robot1"
    if not run_dir.exists():
        return None
    run = read_run(str(run_dir))
    dims = run.recipe["space"]["dimensions"]
    names = ["B_max", "f", "alpha1", "alpha2"]
    ranges = np.array([_span(dims[n]) for n in names])
    x = np.array([[float(r["params"][n]) for n in names] for r in run.completed])
    y = np.array([r["score"] for r in run.completed])
    noise = _noise_variance()
    kernel = ConstantKernel(signal_variance, "fixed") * RBF(ranges / 4, "fixed") + WhiteKernel(noise, "fixed")
    return float(GaussianProcessRegressor(kernel, optimizer=None).fit(x, y).log_marginal_likelihood_value_)


def _span(spec: dict) -> float:
    if "segments" in spec:
        return spec["segments"][-1]["high"] - spec["segments"][0]["low"]
    return spec["high"] - spec["low"]


def _noise_variance() -> float:
    """The paper's rule: the largest repeat variance of robot 1's Fig. 2b sweep."""
    from gaitctl.runs.sources import read_run

    run = read_run(str(ROOT / "results/millirobot/freq-sweep/robot1"))
    return max(float(np.var([x["score"] for x in r["repeats"]], ddof=1)) for r in run.state.completed)


def reproduction() -> str:
    out = []
    for reading, (folder, variance) in READINGS.items():
        report = ROOT / folder / "report" / "millirobot.md"
        if not report.exists():
            continue
        text = report.read_text()
        gains = text[text.index("## P_LR gain"):] if "## P_LR gain" in text else ""
        lml = evidence(variance)
        said = f"; log marginal likelihood of the prior-generation data: {lml:.1f}" if lml is not None else ""
        out.append(f"### Signal variance: {reading}{said}\n\n"
                   + gains.split("\n", 1)[1].strip() + "\n")
    return "\n".join(out) or "Not run yet: `bash recipes/millirobot/reproduce.sh`."


def learning_runs(folder: str):
    """The report's data object of the learning runs below `folder`, or None."""
    from gaitctl.report.extract import find_runs
    from gaitctl.runs.sources import read_run
    from gaitctl.systems.millirobot.report import extract

    path = ROOT / folder
    return extract([read_run(str(p)) for p in find_runs(path)]) if path.exists() else None


def acceptance(fitted: dict) -> str:
    from gaitctl.systems.millirobot.report import gain_ci

    s = loo_summary(fitted)
    lines = [f"- leave-one-out, held-out Table I optima in the top {TOP_FRACTION} % of the refitted grid for at least "
             f"{TOP_COUNT} of {s['n']}: {s['top']} of {s['n']}, **{'met' if s['top'] >= TOP_COUNT else 'not met'}**;",
             f"- leave-one-out, mean |error| of the held-out strides at most {LOO_ERROR} %: {s['error']:.0f} % "
             f"(mean of the others {s['others']:.0f} %), **{'met' if s['error'] <= LOO_ERROR else 'not met'}**;"]
    report = learning_runs("results/millirobot")
    if report is None or not report.run_means:
        lines.append("- P_LR and the prior's gain: not run yet (`bash recipes/millirobot/reproduce.sh`).")
        return "\n".join(lines) + "\n"
    within, positive, above = [], [], []
    for robot, kinds in sorted(report.run_means.items()):
        paper = calibration.PAPER_P_LR[robot][0]
        if kinds.get("no prior"):
            got = float(np.mean(kinds["no prior"]))
            within.append((robot, got, abs(got / paper - 1) <= P_LR_WITHIN / 100))
        if kinds.get("no prior") and kinds.get("prior"):
            gain, low, _ = gain_ci(kinds["no prior"], kinds["prior"])
            positive.append(gain > 0)
            above.append(low > 0)
    said = ", ".join(f"robot {r} {got:.2f} mm ({100 * (got / calibration.PAPER_P_LR[r][0] - 1):+.0f} %)"
                     for r, got, _ in within)
    lines.append(f"- P_LR without the prior within {P_LR_WITHIN} % of the paper's on each robot: {said}, "
                 f"**{'met' if within and all(ok for *_, ok in within) else 'not met'}** "
                 f"({sum(ok for *_, ok in within)} of {len(within)});")
    lines.append(f"- the prior's gain positive on all three robots: {sum(positive)} of {len(positive)}, "
                 f"**{'met' if len(positive) == 3 and all(positive) else 'not met'}**; its 95 % interval above 0 on at "
                 f"least {GAIN_INTERVALS}: {sum(above)}, **{'met' if sum(above) >= GAIN_INTERVALS else 'not met'}**.")
    return "\n".join(lines) + "\n"


def main() -> None:
    figures = ROOT / "results/millirobot/report"
    for name in ("fig2b_stride_vs_f.png", "fig7_p_lr.png", "fig4_gp_projections.png"):
        if (figures / name).exists():
            shutil.copyfile(figures / name, DOC.parent / f"millirobot_{name}")
    fitted = json.loads(CALIBRATION.read_text())
    replace_section(DOC, "calibration table", calibration_table(fitted), SCRIPT)
    replace_section(DOC, "fitted parameters", parameters_table(fitted), SCRIPT)
    replace_section(DOC, "identifiability", identifiability_table(fitted), SCRIPT)
    replace_section(DOC, "leave-one-out", loo_table(fitted), SCRIPT)
    replace_section(DOC, "coarse sweep", coarse_sweep(), SCRIPT)
    replace_section(DOC, "reproduction", reproduction(), SCRIPT)
    replace_section(DOC, "acceptance", acceptance(fitted), SCRIPT)
    witness.write(ROOT / "recipes" / "millirobot" / "witness.json", DOC, ["reproduction", "acceptance"], SCRIPT,
                  WITNESSED, ROOT)
    print("updated", DOC)


if __name__ == "__main__":
    main()
