"""Regenerates the generated sections of docs/millirobot.md: the paper vs simulator table of
every calibration point (from gaitctl/systems/millirobot/calibration.json) and, when
recipes/millirobot/reproduce.sh has run, the P_LR gains of both signal-variance readings and
the evidence (GP log marginal likelihood) each reading has on the prior-generation data;
copies the report's Fig. 2b and Fig. 7 next to it.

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

from gaitctl.report.docsections import replace_section  # noqa: E402
from gaitctl.systems.millirobot import calibration  # noqa: E402
from gaitctl.systems.millirobot.model import CALIBRATION  # noqa: E402

DOC = ROOT / "docs" / "millirobot.md"
SCRIPT = "recipes/millirobot/update_docs.py"
READINGS = {"variance 1.85 mm² (the text)": ("results/millirobot", 1.85),
            "sigma_f = 1.85 mm, variance 3.42 mm² (the reason given)": ("results/millirobot-sigma-f", 1.85**2)}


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


def main() -> None:
    figures = ROOT / "results/millirobot/report"
    for name in ("fig2b_stride_vs_f.png", "fig7_p_lr.png"):
        if (figures / name).exists():
            shutil.copyfile(figures / name, DOC.parent / f"millirobot_{name}")
    fitted = json.loads(CALIBRATION.read_text())
    replace_section(DOC, "calibration table", calibration.table_markdown(fitted), SCRIPT)
    replace_section(DOC, "reproduction", reproduction(), SCRIPT)
    print("updated", DOC)


if __name__ == "__main__":
    main()
