"""Regenerates docs/campaign.md's table of Bayesian optimisation beside its peers, and
docs/bayesian.md's table of the fitted mode against its targets, from the runs of
recipes/campaigns/bo_peers.yaml (after `bash recipes/campaigns/reproduce.sh`), copies the
campaign's figures next to it, and writes the reproduction's witnesses
(recipes/campaigns/witness*.json, gaitctl/apps/witness.py). docs/bayesian.md's tables of one
choice at a time and of the design size come from bo_ablations.yaml's and bo_design_size.yaml's
runs, where they are present.

    python recipes/campaigns/update_docs.py      # from the repository root
"""

from __future__ import annotations

import itertools
import os
import platform
import shutil
import sys
from datetime import date
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.apps import witness  # noqa: E402
from gaitctl.apps.campaign.expand import load_campaign  # noqa: E402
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
ABLATIONS = ROOT / "results" / "campaigns" / "bo_ablations"
DESIGN_SIZE = ROOT / "results" / "campaigns" / "bo_design_size"
HARTMANN6_AT_20 = ROOT / "results" / "campaigns" / "bo_hartmann6_at_20"
#: the runs tests/test_reproduction_witness.py makes again, by their first trials: each simulator
#: of the table, and `bayesian` past its 10-point initial design on a function
WITNESSED = {RESULTS / "millirobot-robot2" / "bayesian-paper" / "seed-1": 2,
             RESULTS / "quadratot-sine5" / "random" / "seed-1": 2,
             RESULTS / "hartmann6" / "bayesian" / "seed-1": 12}

#: the one-choice-at-a-time campaigns' runs made again, each past its initial design
ABLATIONS_WITNESSED = {
    ABLATIONS / "hartmann6" / "rbf-kernel" / "seed-1": ("recipes/campaigns/bo_ablations.yaml", 12),
    ABLATIONS / "quadratot-sine5" / "short-design" / "seed-1": ("recipes/campaigns/bo_ablations.yaml", 6),
    DESIGN_SIZE / "millirobot-robot2" / "d5" / "seed-11": ("recipes/campaigns/bo_design_size.yaml", 6),
    HARTMANN6_AT_20 / "hartmann6" / "d7-xi" / "seed-11": ("recipes/campaigns/bo_hartmann6_at_20.yaml", 9)}

#: the fitted mode's targets (docs/bayesian.md): (problem, evaluations, the best f to reach)
TARGETS = [("branin", 50, 0.3985), ("hartmann6", 20, -2.95), ("hartmann6", 50, -3.31)]
RECOMMENDED, PEERS = "bayesian", ("optuna_gp", "optuna_tpe", "skopt_gp")


def _comparison(results: Path = RESULTS):
    members, missing = members_of_campaign(results)
    members, skipped = comparable(members, AT)
    return members, compare(members, missing + skipped)


def _computed(members, campaign: str) -> str:
    runs = len({m.report.run for m in members})
    return (f"Computed {date.today().isoformat()} from the {runs} runs of `{campaign}` on {os.cpu_count()} cores "
            f"({platform.machine()}, Python {platform.python_version()}), load average {os.getloadavg()[0]:.1f} "
            f"when the table was written.")


def _campaign_order(campaign: str, results: Path) -> tuple[list[str], list[str]]:
    """The problems' and the optimisers' names in the order the campaign file lists them."""
    runs = load_campaign(ROOT / campaign, root=results).runs
    return list(dict.fromkeys(r.problem for r in runs)), list(dict.fromkeys(r.optimiser for r in runs))


def _p_values(comparison) -> dict:
    return {(p.problem, p.budget, frozenset((p.first, p.second))): p.p for p in comparison.pairs}


def ablations_table(members, comparison, recommended_finals: dict | None) -> str:
    """Median best of each choice changed on its own, with the p-value against the recommended
    configuration where it is below 0.05; then which differences those are, counted."""
    campaign = "recipes/campaigns/bo_ablations.yaml"
    problems, choices = _campaign_order(campaign, ABLATIONS)
    ranks = {(r.problem, r.budget, r.optimiser): r for r in comparison.ranks}
    p_of = _p_values(comparison)
    base = choices[0]
    rows, significant, tests = [], [], 0
    for problem in problems:
        for at in AT:
            cells = []
            for choice in choices:
                rank = ranks.get((problem, at, choice))
                if rank is None:
                    cells.append("")
                    continue
                p = p_of.get((problem, at, frozenset((choice, base)))) if choice != base else None
                tests += p is not None
                if p is not None and p < 0.05:
                    other = ranks[(problem, at, base)]
                    significant.append(f"{choice} on {problem} at {at} ({rank.median:.4g} against "
                                       f"{other.median:.4g}, p = {p:.2g})")
                cells.append(f"{rank.median:.4g}" + (f" (p = {p:.2g})" if p is not None and p < 0.05 else ""))
            rows.append(f"| {problem} | {at} | " + " | ".join(cells) + " |")
    table = (f"| problem | trials | {' | '.join(choices)} |\n|{'---|' * (len(choices) + 2)}\n" + "\n".join(rows))
    found = (f"{len(significant)} of the {tests} tests against {base} reach p < 0.05"
             + (f": {'; '.join(significant)}." if significant else "."))
    parts = [_computed(members, campaign), table, found]
    if recommended_finals is not None:
        same = recommended_finals["same"]
        parts.append(f"{base}'s runs against bo_peers.yaml's `{RECOMMENDED}` runs of the same recipes and seeds: "
                     f"{same} of {recommended_finals['runs']} end on the same best score"
                     + ("." if same == recommended_finals["runs"] else
                        f"; the others differ: {', '.join(recommended_finals['differ'])}."))
    return "\n\n".join(parts)


def design_size_table(members, comparison) -> str:
    """Median best of each design size with its mean rank among the problem's runs in brackets,
    then the smallest p-value between any two sizes."""
    campaign = "recipes/campaigns/bo_design_size.yaml"
    problems, sizes = _campaign_order(campaign, DESIGN_SIZE)
    ranks = {(r.problem, r.budget, r.optimiser): r for r in comparison.ranks}
    p_of = _p_values(comparison)
    rows, worst, smallest = [], {size: 0 for size in sizes}, None
    for problem in problems:
        for at in AT:
            cell = [ranks[(problem, at, size)] for size in sizes if (problem, at, size) in ranks]
            if not cell:
                continue
            rows.append(f"| {problem} | {at} | " + " | ".join(f"{r.median:.4g} ({r.mean_rank:.1f})" for r in cell) + " |")
            worst[max(cell, key=lambda r: r.mean_rank).optimiser] += 1
            for first, second in itertools.combinations(sizes, 2):
                p = p_of.get((problem, at, frozenset((first, second))))
                if p is not None and (smallest is None or p < smallest[0]):
                    smallest = (p, problem, at, first, second)
    runs = max((r.runs for r in comparison.ranks), default=0)
    table = (f"| problem | trials | {' | '.join(sizes)} |\n|{'---|' * (len(sizes) + 2)}\n" + "\n".join(rows)
             + f"\n\nMedian best of {runs} seeds, mean rank among the problem's runs at that budget in brackets "
               f"(1 is the best).")
    cells = len(rows)
    summary = ("Worst mean rank: " + ", ".join(f"{size} in {n} of {cells} cells" for size, n in worst.items())
               + (f". The smallest p between any two sizes in any cell is {smallest[0]:.2g} ({smallest[3]} against "
                  f"{smallest[4]}, {smallest[1]} at {smallest[2]})." if smallest else "."))
    return "\n\n".join([_computed(members, campaign), table, summary])


def hartmann6_at_20_table() -> str:
    """Every configuration run on Hartmann-6 at 20 evaluations on seeds 11-30 (the design-size
    campaign's and bo_hartmann6_at_20.yaml's): its median best, IQR and the runs reaching the
    target."""
    target = -next(t for problem, at, t in TARGETS if (problem, at) == ("hartmann6", 20))
    rows, runs = [], 0
    for results in (DESIGN_SIZE, HARTMANN6_AT_20):
        members, _ = members_of_campaign(results)
        members, _ = comparable([m for m in members if m.problem == "hartmann6"], [20])
        runs += len(members)
        for rank in compare(members).ranks:
            finals = [m.report.best_so_far[-1] for m in members if m.optimiser == rank.optimiser]
            rows.append((rank.median, f"| {rank.optimiser} | {results.name} | {rank.median:.4g} | {rank.q25:.3g} .. "
                                      f"{rank.q75:.3g} | {sum(f >= target for f in finals)} of {len(finals)} |"))
    rows.sort(key=lambda row: -row[0])
    best = rows[0][0]
    return "\n\n".join([
        f"Computed {date.today().isoformat()} from {runs} runs, each read after 20 evaluations.",
        "| configuration | campaign | median best | IQR | runs reaching 2.95 |\n|---|---|---|---|---|\n"
        + "\n".join(text for _, text in rows),
        f"The best median is {best:.4g}: " + ("the target is met." if best >= target
                                              else f"{target - best:.2g} short of the target.")])


def _recommended_against_peers(ablation_members, peer_members) -> dict:
    """Whether the ablation campaign's recommended runs end where bo_peers' bayesian runs do:
    the same recipes and seeds, so they should."""
    def finals(members, name):
        return {(m.problem, m.budget, m.seed): m.report.best_so_far[-1] for m in members if m.optimiser == name}
    ours, theirs = finals(ablation_members, "recommended"), finals(peer_members, RECOMMENDED)
    shared = sorted(set(ours) & set(theirs))
    differ = [f"{p} at {b} seed {s}" for p, b, s in shared if ours[(p, b, s)] != theirs[(p, b, s)]]
    return {"runs": len(shared), "same": len(shared) - len(differ), "differ": differ}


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
    if ABLATIONS.exists():
        ablation_members, ablation = _comparison(ABLATIONS)
        replace_section(BAYESIAN, "ablations", ablations_table(
            ablation_members, ablation, _recommended_against_peers(ablation_members, members)), SCRIPT)
    if DESIGN_SIZE.exists():
        replace_section(BAYESIAN, "design-size", design_size_table(*_comparison(DESIGN_SIZE)), SCRIPT)
    if DESIGN_SIZE.exists() and HARTMANN6_AT_20.exists():
        replace_section(BAYESIAN, "hartmann6-at-20", hartmann6_at_20_table(), SCRIPT)
    if ABLATIONS.exists() and DESIGN_SIZE.exists() and HARTMANN6_AT_20.exists():
        witness.write(ROOT / "recipes" / "campaigns" / "witness_ablations.json", BAYESIAN,
                      ["ablations", "design-size", "hartmann6-at-20"], SCRIPT,
                      {run: {"campaign": campaign} for run, (campaign, _) in ABLATIONS_WITNESSED.items()}, ROOT,
                      {run: trials for run, (_, trials) in ABLATIONS_WITNESSED.items()})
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
