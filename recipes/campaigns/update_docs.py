"""Regenerates docs/campaign.md's table of Bayesian optimisation beside its peers from the runs
of recipes/campaigns/bo_peers.yaml (after `bash recipes/campaigns/reproduce.sh`), copies the
campaign's figures next to it, and writes the reproduction's witness
(recipes/campaigns/witness.json, gaitctl/apps/witness.py).

    python recipes/campaigns/update_docs.py      # from the repository root
"""

from __future__ import annotations

import os
import platform
import shutil
import sys
from datetime import date
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.apps import witness  # noqa: E402
from gaitctl.apps.campaign.report import members_of_campaign  # noqa: E402
from gaitctl.report import comparison_render  # noqa: E402
from gaitctl.report.comparison import comparable, compare  # noqa: E402
from gaitctl.report.docsections import replace_section  # noqa: E402

DOC = ROOT / "docs" / "campaign.md"
SCRIPT = "recipes/campaigns/update_docs.py"
CAMPAIGN = "recipes/campaigns/bo_peers.yaml"
RESULTS = ROOT / "results" / "campaigns" / "bo_peers"
AT = [20, 50]
#: the runs tests/test_reproduction_witness.py makes again, by their first trials: each simulator
#: of the table, and `bayesian` past its 10-point initial design on a function
WITNESSED = {RESULTS / "millirobot-robot2" / "bayesian-paper" / "seed-1": 2,
             RESULTS / "quadratot-sine5" / "random" / "seed-1": 2,
             RESULTS / "hartmann6" / "bayesian" / "seed-1": 12}


def peers_table() -> str:
    members, missing = members_of_campaign(RESULTS)
    members, skipped = comparable(members, AT)
    comparison = compare(members, missing + skipped)
    runs = len({m.report.run for m in members})
    head = (f"Computed {date.today().isoformat()} from the {runs} runs of `{CAMPAIGN}` on {os.cpu_count()} cores "
            f"({platform.machine()}, Python {platform.python_version()}), load average {os.getloadavg()[0]:.1f} when "
            f"the table was written.")
    left = [f"not compared: {run} ({why})" for run, why in comparison.skipped]
    return "\n\n".join([head, comparison_render.medians_side_by_side(comparison).strip(), *left])


def main() -> None:
    if not RESULTS.exists():
        raise SystemExit(f"{RESULTS}: no runs; run bash recipes/campaigns/reproduce.sh first")
    replace_section(DOC, "peers", peers_table(), SCRIPT)
    figures = RESULTS / "figures"
    for figure in sorted(figures.glob("*.png")) if figures.exists() else []:
        shutil.copy(figure, ROOT / "docs" / f"campaign_{figure.name}")
    witness.write(ROOT / "recipes" / "campaigns" / "witness.json", DOC, ["peers"], SCRIPT,
                  {run: {"campaign": CAMPAIGN} for run in WITNESSED}, ROOT, WITNESSED)


if __name__ == "__main__":
    main()
