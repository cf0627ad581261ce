"""Regenerates the generated sections of docs/quadratot.md: the robot vs simulator table of
every calibration point (from gaitctl/systems/quadratot/calibration.json) and, when
recipes/quadratot/reproduce.sh has run, the strategy comparison on the calibrated simulator
beside the report's Table 1; copies the comparison's Fig. 5 next to it.

    python recipes/quadratot/update_docs.py      # from the repository root
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.report.docsections import replace_section  # noqa: E402
from gaitctl.report.extract import find_runs  # noqa: E402
from gaitctl.report.intervals import format_interval, mean_ci  # noqa: E402
from gaitctl.runs.sources import read_run  # noqa: E402
from gaitctl.systems.quadratot import report as quadratot  # noqa: E402
from gaitctl.systems.quadratot.calibration import QUANTILES  # noqa: E402
from gaitctl.systems.quadratot.simulator import CALIBRATION  # noqa: E402

DOC = ROOT / "docs" / "quadratot.md"
SCRIPT = "recipes/quadratot/update_docs.py"
SIM_RESULTS = ROOT / "results" / "quadratot" / "sim"
BUMP_RESULTS = ROOT / "results" / "quadratot" / "bump"
NOT_RUN = "Not run yet: `bash recipes/quadratot/reproduce.sh`."


def calibration_table(fitted: dict) -> str:
    a, residuals = fitted["agreement"], fitted["residuals"]
    rows = [f"| random search, {q:.3g} quantile of the speed (body lengths/min) | {real:.2f} | {sim:.2f} | {res:+.2f} |"
            for q, real, sim, res in zip(QUANTILES, a["real_quantiles"], a["sim_quantiles"], residuals)]
    k = len(QUANTILES)
    rows += [f"| random search, fraction above 5 body lengths/min | {a['real_above_5']:.3f} | {a['sim_above_5']:.3f} | — |",
             f"| random search, fastest of the 200 gaits | {a['real_max']:.2f} | {a['sim_max']:.2f} | — |",
             f"| random search, rank correlation gait by gait | 1 | {a['random_spearman']:.2f} | {residuals[k]:+.2f} |"]
    for (key, r), res in zip(a["sweep_r"].items(), residuals[k + 1:]):
        vector, name = key.split(":")
        rows.append(f"| explore sweep of {name} around ({vector}), correlation with the robot's | 1 | {r:.2f} | {res:+.2f} |")
    body = "\n".join(f"`{name}` = {value:.4g}" for name, value in fitted["body"].items())
    return ("| calibration point | robot | simulator | residual |\n|---|---|---|---|\n" + "\n".join(rows) +
            f"\n\nResiduals: quantiles as log((sim + 0.05) / (robot + 0.05)), correlations as 1 - r (the "
            f"sweeps' weighted by one half). Sum of squares {fitted['cost']:.3f} after "
            f"{fitted['evaluations']} evaluations, {fitted['unfitted_cost']:.3f} before the fit. Fitted: "
            + ", ".join(body.split("\n")) + ".\n")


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
    count = sum(len(v) for cells in report.best.values() for v in cells.values())
    text = "\n".join(quadratot.beside_the_robot(report)[2:]) + f"\n\n{count} runs."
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
    replace_section(DOC, "calibration table", calibration_table(json.loads(CALIBRATION.read_text())), SCRIPT)
    replace_section(DOC, "comparison", comparison(), SCRIPT)
    replace_section(DOC, "bump comparison", bump(), SCRIPT)
    print("updated", DOC)


if __name__ == "__main__":
    main()
