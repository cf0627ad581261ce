"""Regenerates the generated sections of docs/quadratot.md: the robot's Table 1, Fig. 5 errors
and trial counts from its logs (tests/data/quadratot_logs), the calibration's held-out tables
and its held-out walks by the robot's speed (gaitctl/systems/quadratot/calibration.json beside
the surrogate's surrogate.json and the logs) and, when
recipes/quadratot/reproduce.sh has run, the strategy comparison on the calibrated simulator
beside the report's Table 1 (the surrogate's ranking's own function and wording) and the
bump's; copies the comparison's Fig. 5 next to it.

    python recipes/quadratot/update_docs.py      # from the repository root
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.apps import witness  # noqa: E402
from gaitctl.report.docsections import replace_section  # noqa: E402
from gaitctl.report.extract import find_runs  # noqa: E402
from gaitctl.report.intervals import format_interval, mean_ci  # noqa: E402
from gaitctl.runs.sources import read_run  # noqa: E402
from gaitctl.systems.quadratot import report as quadratot  # noqa: E402
from gaitctl.systems.quadratot.simulator import CALIBRATION  # noqa: E402

DOC = ROOT / "docs" / "quadratot.md"
SCRIPT = "recipes/quadratot/update_docs.py"
SIM_RESULTS = ROOT / "results" / "quadratot" / "sim"
BUMP_RESULTS = ROOT / "results" / "quadratot" / "bump"
SIM_RUNS = "each with a budget of 40 trials and the no-improvement rule at one half (the sim_ recipes)"
SESSION = "sessions/quadratot_comparison.yaml"
#: the runs tests/test_reproduction_witness.py makes again as the session makes them, by their
#: first two trials: uniform hill climbing from (a) on the MuJoCo simulator and on the bump
WITNESSED = [SIM_RESULTS / "uniform_hill_climb" / "a" / "seed-1", BUMP_RESULTS / "uniform_hill_climb" / "a" / "seed-1"]
NOT_RUN = "Not run yet: `bash recipes/quadratot/reproduce.sh`."
LOGS = ROOT / "tests" / "data" / "quadratot_logs"
#: the robot's speed bands the held-out walks are read in (body lengths/min), and the speed
#: above which a gait counts as fast
BANDS, FAST = (0, 0.5, 2, 5, 10, np.inf), 5


def robot_logs() -> str:
    """Table 1, Fig. 5's standard errors and each learning log's trials, from the robot's
    logs imported as `gaitctl import quadratot` imports them."""
    from gaitctl.systems.quadratot.logs import import_logs

    with tempfile.TemporaryDirectory() as scratch:
        import_logs(sorted(LOGS.glob("log_*.txt")), scratch)
        report = quadratot.extract(_runs(Path(scratch)))
    head = ["", *(v.upper() for v in report.vectors), "Average"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(row) + " |" for row in quadratot.table(report)]
    errors = ", ".join(f"{quadratot.STRATEGY_TITLES[s]} {report.average(s)[1]:.2f}" for s in report.best)
    lines += ["", f"Fig. 5 standard errors (over the three vectors): {errors}.", "",
              "Trials of each learning log (A, B, C):", "",
              "| strategy | trials | " + " | ".join(v.upper() for v in report.vectors) + " |",
              "|---|---|" + "---|" * len(report.vectors)]
    for strategy in report.best:
        counts = [len(report.curves[v][strategy][0]) for v in report.vectors]  # one log per cell
        lines.append(f"| {quadratot.STRATEGY_TITLES[strategy]} | {min(counts)}-{max(counts)} | "
                     + " | ".join(str(c) for c in counts) + " |")
    every = [len(c) for by_vector in report.curves.values() for runs in by_vector.values() for c in runs]
    lines += ["", f"{len(every)} learning logs, {min(every)}-{max(every)} trials each."]
    return "\n".join(lines) + "\n"


def speed_bands(fitted: dict, logs: list) -> str:
    """The fitted body's held-out walks (calibration.json's `predicted`) by the robot's speed
    of each gait, and how many of the training and the learning logs' gaits are fast."""
    forward = fitted["splits"]["held_out"]
    by_name = {log.name: log for log in logs}
    robot = np.concatenate([by_name[name].gait_speeds for name in forward["predicted"]])
    model = np.concatenate([np.asarray(walked) for walked in forward["predicted"].values()])
    lines = ["| robot's speed (body lengths/min) | held-out gaits | robot, median | model, median |", "|---|---|---|---|"]
    for low, high in zip(BANDS, BANDS[1:]):
        inside = (robot >= low) & (robot < high)
        band = f"{low:g}-{high:g}" if np.isfinite(high) else f"{low:g} and above"
        lines.append(f"| {band} | {int(inside.sum())} | {np.median(robot[inside]):.2f} | {np.median(model[inside]):.2f} |")
    train = np.concatenate([by_name[name].gait_speeds for name in forward["metrics"]["train"]])
    learning = np.concatenate([log.gait_speeds for log in logs if log.learning])
    lines += ["", f"Gaits above {FAST} body lengths/min: {100 * np.mean(train > FAST):.1f} % of the training logs' "
              f"({_logs(forward['metrics']['train'])}, {len(train)} gaits), {100 * np.mean(learning > FAST):.0f} % "
              f"of the learning logs' ({len(learning)} gaits)."]
    return "\n".join(lines) + "\n"


def _metrics_row(model: str, m: dict) -> str:
    s = m["speed_median"]
    return (f"| {model} | {s['predicted']:.2f} / {s['robot']:.2f} = {s['ratio']:.2f} | {m['best_ratio_median']:.2f}, "
            f"{m['best_within_factor_2']} of {len(m['best_gaits'])} | {m['spearman_within_median']:.2f} "
            f"| {m['spearman_pooled']:.2f} | {m['rmse']:.2f} |")


def _mean_row(m: dict) -> str:
    b, s = m["mean_baseline"], m["speed_median"]
    return (f"| the training mean ({b['prediction']:.2f}) | {b['prediction']:.2f} / {s['robot']:.2f} = "
            f"{b['speed_ratio_median']:.2f} | {b['best_ratio_median']:.2f}, {b['best_within_factor_2']} of "
            f"{len(m['best_gaits'])} | — | — | {b['rmse']:.2f} |")


def _logs(names: list[str]) -> str:
    kinds = sorted({name.rpartition("_")[0] for name in names})
    return " + ".join(f"{kind.replace('_', ' ')} ({', '.join(n.rpartition('_')[2] for n in names if n.rpartition('_')[0] == kind)})"
                      for kind in kinds)


def calibration_tables(fitted: dict, surrogate: dict, learning: dict[str, dict]) -> str:
    """The held-out metrics of both splits beside their baselines, the fitted parameters with
    their sources, and the best learnt gaits; `learning` holds the held-out split's metrics
    on its 15 learning logs alone, to stand beside the
    surrogate's, whose held-out logs those are."""
    head = ("| model | median speed: model / robot (ratio) | best gait of each held-out learning log (or log): "
            "median model / robot, within a factor 2 | Spearman within a log (median) | Spearman pooled | RMSE |\n"
            "|---|---|---|---|---|---|")
    lines = []
    for name, title in (("held_out", "Fitted on the random-search logs"), ("reverse", "Fitted on the learning logs")):
        split = fitted["splits"][name]
        m = split["metrics"]
        lines += [f"{title} ({split['training_gaits'] and sum(split['training_gaits'].values())} training gaits"
                  + (f", every {split['training_every']}th of each log" if split["training_every"] > 1 else "")
                  + f"), tested on {_logs(m['test'])}: {m['test_gaits']} gaits.", "", head,
                  _metrics_row("MuJoCo QuadraTot, fitted", m), _metrics_row("the unfitted body", split["unfitted"]),
                  _mean_row(m)]
        if name == "held_out":
            lines += [_metrics_row("fitted, on the 15 learning logs alone", learning["fitted"]),
                      _metrics_row("surrogate GP (surrogate.json; trained on random search + explore, tested on "
                                   "the 15 learning logs)", surrogate["held_out"])]
        else:
            lines.append(_metrics_row("surrogate GP (surrogate.json; trained on the learning logs, tested on random "
                                      "search + explore)", surrogate["reverse"]))
        lines.append("")
    lines += ["RMSE in body lengths/min over the held-out gaits; a constant prediction ranks nothing, so the training "
              "mean has no Spearman. The robot's own repeats (the explore points' two measurements) rank gaits at "
              f"Spearman {surrogate['noise']['repeat_spearman']['pooled']:.2f} pooled "
              f"({surrogate['noise']['repeat_spearman']['explore_a']:.2f} around (a), "
              f"{surrogate['noise']['repeat_spearman']['explore_b']:.2f} around (b)).", ""]
    forward, reverse = fitted["splits"]["held_out"], fitted["splits"]["reverse"]
    lines += ["| parameter | range | fitted on random search | fitted on the learning logs | unfitted | source |",
              "|---|---|---|---|---|---|"]
    for name, spec in fitted["fitted"].items():
        low, high = spec["range"]
        lines.append(f"| `{name}` | {low:g}-{high:g} | {forward['body'][name]:.4g} | {reverse['body'][name]:.4g} "
                     f"| {fitted['unfitted_body'][name]:.4g} | {spec['source']} |")
    for name in ("inner_sign", "outer_sign"):
        lines.append(f"| `{name}` | -1, +1 | {forward['body'][name]:+g} | {reverse['body'][name]:+g} "
                     f"| {fitted['unfitted_body'][name]:+g} | the servo's mounting: tried both ways |")
    lines += ["", "Fixed: " + "; ".join(f"{k}: {v}" for k, v in fitted["fixed"].items()) + ".", "",
              f"Cost (mean squared log speed ratio plus one minus Spearman, over the training gaits): "
              f"{forward['cost']:.3f} fitted against {forward['unfitted_cost']:.3f} unfitted on random search "
              f"({forward['evaluations']} evaluations), {reverse['cost']:.3f} against {reverse['unfitted_cost']:.3f} "
              f"on the learning logs ({reverse['evaluations']} evaluations). The robot kind uses the first fit.", "",
              "The fitted body (fitted on random search) on the best gait of each learning log:", "",
              "| learning log | robot's best | simulated there | unfitted body there | Spearman within the log |",
              "|---|---|---|---|---|"]
    m, u = forward["metrics"], forward["unfitted"]
    for name, gait in m["best_gaits"].items():
        lines.append(f"| {name.replace('_', ' ')} | {gait['robot']:.2f} | {gait['predicted']:.2f} "
                     f"| {u['best_gaits'][name]['predicted']:.2f} | {m['spearman_within_log'][name]:.2f} |")
    return "\n".join(lines) + "\n"


def write_calibration(fitted: dict) -> None:
    """The calibration section from calibration.json, surrogate.json and the logs."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import fit_surrogate

    from gaitctl.systems.quadratot.surrogate import SURROGATE

    logs = fit_surrogate.read_logs()
    forward = fitted["splits"]["held_out"]
    train = [log for log in logs if log.name in forward["metrics"]["train"]]
    learning = [log for log in logs if log.learning]
    on_learning = {"fitted": fit_surrogate.held_out_metrics({k: np.array(v) for k, v in forward["predicted"].items()},
                                                            train, learning)}
    replace_section(DOC, "calibration table", calibration_tables(fitted, json.loads(SURROGATE.read_text()),
                                                                 on_learning), SCRIPT)
    replace_section(DOC, "speed bands", speed_bands(fitted, logs), SCRIPT)


def _runs(folder: Path):
    return [read_run(str(d)) for d in find_runs(folder)] if folder.exists() else []


def comparison() -> str:
    runs = _runs(SIM_RESULTS)
    report = quadratot.extract(runs)
    if report is None:
        return NOT_RUN
    fig5 = SIM_RESULTS / "report" / "quadratot_fig5_average.png"
    if fig5.exists():
        shutil.copyfile(fig5, DOC.parent / "quadratot_sim_fig5.png")
    text = quadratot.ranking_beside_table1(report, "simulator", SIM_RUNS).rstrip("\n")
    hyperneat = [max(t["score"] for t in r.completed) for r in runs
                 if r.recipe["optimiser"]["kind"] == "hyperneat" and r.completed]
    if hyperneat:
        text += (f" HyperNEAT (no starting vector; {len(hyperneat)} seeds): mean best "
                 f"{format_interval(*mean_ci(hyperneat))}.")
    return text + "\n"


def bump() -> str:
    report = quadratot.extract(_runs(BUMP_RESULTS))
    if report is None:
        return NOT_RUN
    head = ["", *(v.upper() for v in report.vectors), "Average ± standard error"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for strategy, row in zip(report.best, quadratot.table(report)):
        lines.append("| " + " | ".join([*row[:-1], f"{row[-1]} ± {report.average(strategy)[1]:.2f}"]) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    replace_section(DOC, "robot's table 1", robot_logs(), SCRIPT)
    write_calibration(json.loads(CALIBRATION.read_text()))
    replace_section(DOC, "comparison", comparison(), SCRIPT)
    replace_section(DOC, "bump comparison", bump(), SCRIPT)
    if SIM_RESULTS.exists() and BUMP_RESULTS.exists():
        witness.write(ROOT / "recipes" / "quadratot" / "witness.json", DOC, ["comparison", "bump comparison"], SCRIPT,
                      {run: {"session": SESSION} for run in WITNESSED}, ROOT)
    print("updated", DOC)


if __name__ == "__main__":
    main()
