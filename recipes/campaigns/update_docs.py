"""Regenerates docs/campaign.md's table of Bayesian optimisation beside its peers, and
docs/bayesian.md's table of the fitted mode against its targets, from the runs of
recipes/campaigns/bo_peers.yaml (after `bash recipes/campaigns/reproduce.sh`), copies the
campaign's figures next to it, and writes the reproduction's witnesses
(recipes/campaigns/witness*.json, gaitctl/apps/witness.py).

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
BAYESIAN = ROOT / "docs" / "bayesian.md"
SCRIPT = "recipes/campaigns/update_docs.py"
CAMPAIGN = "recipes/campaigns/bo_peers.yaml"
RESULTS = ROOT / "results" / "campaigns" / "bo_peers"
AT = [20, 50]
#: the runs tests/test_reproduction_witness.py makes again, by their first trials: each simulator
#: of the table, and `bayesian` past its 10-point initial design on a function
WITNESSED = {RESULTS / "millirobot-robot2" / "bayesian-paper" / "seed-1": 2,
             RESULTS / "quadratot-sine5" / "random" / "seed-1": 2,
             RESULTS / "hartmann6" / "bayesian" / "seed-1": 12}


#: the fitted mode's targets (docs/bayesian.md): (problem, evaluations, the best f to reach)
TARGETS = [("branin", 50, 0.3985), ("hartmann6", 20, -2.95), ("hartmann6", 50, -3.31)]
RECOMMENDED, PEERS = "bayesian", ("optuna_gp", "optuna_tpe", "skopt_gp")


def _comparison():
    members, missing = members_of_campaign(RESULTS)
    members, skipped = comparable(members, AT)
    return members, compare(members, missing + skipped)


def targets_table(members, comparison) -> str:
    """The recommended configuration against its targets and its peers; scores are -f."""
    ranks = {(r.problem, r.budget, r.optimiser): r for r in comparison.ranks}
    p_of = {(p.problem, p.budget, frozenset((p.first, p.second))): p.p for p in comparison.pairs}
    rows = []
    for problem, at, target in TARGETS:
        rank = ranks[(problem, at, RECOMMENDED)]
        finals = [m.report.best_so_far[-1] for m in members
                  if (m.problem, m.budget, m.optimiser) == (problem, at, RECOMMENDED)]
        reached = sum(-best <= target for best in finals)
        met = "yes" if -rank.median <= target else f"no, by {-rank.median - target:.2g}"
        regret = f"regret {rank.median_regret:.2g}; " if rank.median_regret is not None else ""
        rows.append(f"| {problem}, {at} evaluations: best <= {target:g} | {-rank.median:.5g} ({regret}IQR of the best "
                    f"{-rank.q75:.4g} .. {-rank.q25:.4g}) | {met}: {reached} of {len(finals)} runs reach it |")
    ahead, behind = [], []
    for (problem, at, name), rank in ranks.items():
        if name != RECOMMENDED:
            continue
        worse = [(peer, ranks[(problem, at, peer)]) for peer in PEERS if (problem, at, peer) in ranks
                 and ranks[(problem, at, peer)].median > rank.median]
        if not worse:
            ahead.append(f"{problem} at {at}")
        for peer, other in worse:
            behind.append(f"{peer} on {problem} at {at} (by {other.median - rank.median:.2g}, "
                          f"p = {p_of[(problem, at, frozenset((peer, RECOMMENDED)))]:.2g})")
    rows.append(f"| at 20 and 50 at least the median of {', '.join(PEERS)}, on every problem | at least level "
                f"with all three on {', '.join(ahead)}; behind {'; '.join(behind)} | {'no' if behind else 'yes'} |")
    return ("| target | measured (median of 10 seeds; scores are -f) | met |\n|---|---|---|\n" + "\n".join(rows)
            + "\n\np: two-sided Mann-Whitney U over the ten seeds.")


def peers_table(members, comparison) -> str:
    runs = len({m.report.run for m in members})
    head = (f"Computed {date.today().isoformat()} from the {runs} runs of `{CAMPAIGN}` on {os.cpu_count()} cores "
            f"({platform.machine()}, Python {platform.python_version()}), load average {os.getloadavg()[0]:.1f} when "
            f"the table was written.")
    left = [f"not compared: {run} ({why})" for run, why in comparison.skipped]
    return "\n\n".join([head, comparison_render.medians_side_by_side(comparison).strip(), *left])


def main() -> None:
    if not RESULTS.exists():
        raise SystemExit(f"{RESULTS}: no runs; run bash recipes/campaigns/reproduce.sh first")
    members, comparison = _comparison()
    replace_section(DOC, "peers", peers_table(members, comparison), SCRIPT)
    replace_section(BAYESIAN, "targets", targets_table(members, comparison), SCRIPT)
    figures = RESULTS / "figures"
    for figure in sorted(figures.glob("*.png")) if figures.exists() else []:
        shutil.copy(figure, ROOT / "docs" / f"campaign_{figure.name}")
    witness.write(ROOT / "recipes" / "campaigns" / "witness.json", DOC, ["peers"], SCRIPT,
                  {run: {"campaign": CAMPAIGN} for run in WITNESSED}, ROOT, WITNESSED)
    targeted = {run: trials for run, trials in WITNESSED.items() if run.parent.name == RECOMMENDED}
    witness.write(ROOT / "recipes" / "campaigns" / "witness_bayesian.json", BAYESIAN, ["targets"], SCRIPT,
                  {run: {"campaign": CAMPAIGN} for run in targeted}, ROOT, targeted)


if __name__ == "__main__":
    main()
