"""Regenerates the generated sections of docs/biped.md: the report of the reproduction's runs
on the 3-D model (results/biped/report/biped.md, written by recipes/biped/reproduce.sh's
`gaitctl report`) and of the same recipes on the frontal-plane model
(results/biped/frontal/report/biped.md), each with when and where it was computed, and the
reproduction's witnesses (recipes/biped/witness.json and witness_frontal.json,
gaitctl/apps/witness.py). reproduce.sh runs it last.

    python recipes/biped/update_docs.py      # from the repository root
"""

from __future__ import annotations

import os
import platform
import re
import sys
from datetime import date
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.apps import witness  # noqa: E402
from gaitctl.report.docsections import replace_section  # noqa: E402

SCRIPT = "recipes/biped/update_docs.py"
RECIPES = ("flat", "feedback", "passive")
#: each generated section: the folder of its runs, its witness, and the runs
#: tests/test_reproduction_witness.py begins again (their first trials): seed 1 of the learner
#: from w = 0, of the hand-designed law and of w = 0, as reproduce.sh makes them
SECTIONS = {
    "reproduction": ("results/biped", "witness.json",
                     {f"results/biped/{name}/seed-1": {"recipe": f"recipes/biped/{name}.yaml", "seed": 1}
                      for name in RECIPES}),
    "frontal": ("results/biped/frontal", "witness_frontal.json",
                {f"results/biped/frontal/{name}/seed-1": {"recipe": f"recipes/biped/{name}.yaml", "seed": 1,
                                                          "set": {"robot.model": "frontal"}}
                 for name in RECIPES}),
}


def reproduction(root: Path, folder: str = "results/biped") -> str:
    """The report's tables (its headings one level down, under the page's own), headed by the
    day, the machine and its load when they were written."""
    report = root / folder / "report" / "biped.md"
    if not report.exists():
        raise SystemExit(f"{report}: no biped report; run bash recipes/biped/reproduce.sh first")
    runs = sum(1 for _ in (root / folder).glob("*/seed-*/log.jsonl"))
    head = (f"Computed {date.today().isoformat()} by `bash recipes/biped/reproduce.sh` on {os.cpu_count()} cores "
            f"({platform.machine()}, Python {platform.python_version()}), load average {os.getloadavg()[0]:.1f} when "
            f"the tables were written; {runs} runs.")
    return f"{head}\n\n" + re.sub(r"(?m)^## ", "#### ", report.read_text().strip())


def main(root: Path = ROOT) -> None:
    doc = root / "docs" / "biped.md"
    for section, (folder, name, runs) in SECTIONS.items():
        replace_section(doc, section, reproduction(root, folder), SCRIPT)
        witness.write(root / "recipes" / "biped" / name, doc, [section], SCRIPT,
                      {root / run: made_by for run, made_by in runs.items()}, root)
    print("updated", doc)


if __name__ == "__main__":
    main()
