"""Regenerates the generated sections of docs/soft_arm.md: the plant's calibration table and
measurements (from the committed plant), and, when recipes/soft_arm/reproduce.sh has run, the
reproduction's tables (the report of results/soft_arm) with the figures the page shows, and
the reproduction's witness (recipes/soft_arm/witness.json, gaitctl/apps/witness.py).

    python recipes/soft_arm/update_docs.py                  # from the repository root
    python recipes/soft_arm/update_docs.py --plant-only     # the calibration and measurements
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import sys
from datetime import date
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.apps import witness  # noqa: E402
from gaitctl.report.docsections import replace_section  # noqa: E402
from gaitctl.systems.soft_arm import calibrate, measure  # noqa: E402

DOC = ROOT / "docs" / "soft_arm.md"
SCRIPT = "recipes/soft_arm/update_docs.py"
RESULTS = ROOT / "results" / "soft_arm"
#: the runs whose first trials tests/test_reproduction_witness.py re-runs, with how reproduce.sh
#: makes them: the double loop's babbling and first bootstrapped iteration with the per-phase
#: ridge ensemble (2 s: the plant, CPG, babbling, bootstrapping and PSO of every variant; the
#: paper's MLP ensemble would take 10 s of the suite's time for its training alone)
WITNESSED = {RESULTS / "trajectory" / "ridge-ensemble" / "seed-1": {"campaign": "recipes/campaigns/soft_arm_trajectory.yaml"}}


def shown_figures() -> dict[str, tuple[str, ...]]:
    """The report's figures the page shows, by the name the page gives them: each the first of
    its candidates the report drew. The reach figures are the variant reach.yaml runs (the
    trust-region support term), Fig. 7 the reuse runs of reuse.yaml's."""
    import yaml

    from gaitctl.systems.soft_arm.figures import file_name
    from gaitctl.systems.soft_arm.results import BASELINE, Group, variant

    def recipe_variant(name: str) -> str:
        return variant(yaml.safe_load((ROOT / "recipes" / "soft_arm" / name).read_text())["optimiser"])

    loop = Group("double_loop", "select-last-three", BASELINE)
    reach = Group("reach-1", "select-last-three", recipe_variant("reach.yaml"))
    reuse = Group("reach", "select-competent-three", recipe_variant("reuse.yaml"))
    shown = {f"soft_arm_{figure}_double_loop.png": (file_name(figure, loop),)
             for figure in ("fig3", "fig2", "fig4", "fig6", "variants")}
    return {**shown, "soft_arm_fig3_reach.png": (file_name("fig3", reach),),
            "soft_arm_fig5_reach.png": (file_name("fig5_reach", reach),),
            "soft_arm_fig7_reuse.png": (file_name("fig7_reuse", reuse),)}


def reproduction() -> str | None:
    """The report of every run under results/soft_arm, with where and when it was computed."""
    from gaitctl.report import find_runs
    from gaitctl.report.run import load_run
    from gaitctl.systems.soft_arm import report

    found = report.extract([load_run(d) for d in find_runs(str(RESULTS))]) if RESULTS.exists() else None
    if found is None:
        return None
    out = RESULTS / "report"
    out.mkdir(parents=True, exist_ok=True)
    drawn = {path.name for path in report.figures(found, out)}
    for shown, candidates in shown_figures().items():
        made = next((name for name in candidates if name in drawn), None)
        if made is None:
            print(f"docs/{shown} left as it was: the report drew none of {', '.join(candidates)}", file=sys.stderr)
        else:
            shutil.copy(out / made, ROOT / "docs" / shown)
    load = os.getloadavg()[0]
    head = (f"Computed {date.today().isoformat()} by `bash recipes/soft_arm/reproduce.sh` on "
            f"{os.cpu_count()} cores ({platform.machine()}, Python {platform.python_version()}), load average "
            f"{load:.1f} when the tables were written; {len(found.runs)} runs.")
    body = report.markdown(found).split("\n", 1)[1]  # the page has its own heading
    return f"{head}\n{body.replace('### ', '#### ')}"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--plant-only", action="store_true", help="only the calibration and the measurements")
    args = parser.parse_args(argv)
    replace_section(DOC, "calibration table", calibrate.calibration_table(), SCRIPT)
    replace_section(DOC, "measurements", measure.measurements_table(), SCRIPT)
    if args.plant_only:
        return
    body = reproduction()
    if body is None:
        raise SystemExit(f"{RESULTS}: no soft arm runs; run bash recipes/soft_arm/reproduce.sh first")
    replace_section(DOC, "reproduction", body, SCRIPT)
    witness.write(ROOT / "recipes" / "soft_arm" / "witness.json", DOC, ["reproduction"], SCRIPT, WITNESSED, ROOT)


if __name__ == "__main__":
    main()
