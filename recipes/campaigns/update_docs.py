"""Regenerates docs/campaign.md's table of Bayesian optimisation beside its peers and what it
shows, docs/bayesian.md's table of the fitted mode against its targets, and docs/peers.md's
cost of one ask, from the runs of recipes/campaigns/bo_peers.yaml (after `bash
recipes/campaigns/reproduce.sh`), copies the campaign's figures next to it, and writes the
reproduction's witnesses (recipes/campaigns/witness*.json, gaitctl/apps/witness.py).
docs/bayesian.md's tables of one choice at a time, of the design size and of the kernel and
start-up come from bo_ablations.yaml's, bo_design_size.yaml's and bo_startup.yaml's runs,
where they are present.

    python recipes/campaigns/update_docs.py      # from the repository root
"""

from __future__ import annotations

import itertools
import shutil
import statistics
import sys
from datetime import date, datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.apps import witness  # noqa: E402
from gaitctl.apps.campaign.expand import load_campaign  # noqa: E402
from gaitctl.apps.campaign.report import members_of_campaign  # noqa: E402
from gaitctl.report import comparison_render  # noqa: E402
from gaitctl.report.comparison import comparable, compare  # noqa: E402
from gaitctl.report.docsections import load_average, machine, replace_section  # noqa: E402
from gaitctl.runs.log import LOG_NAME, read_log  # noqa: E402

DOC = ROOT / "docs" / "campaign.md"
BAYESIAN = ROOT / "docs" / "bayesian.md"
PEERS_DOC = ROOT / "docs" / "peers.md"
SCRIPT = "recipes/campaigns/update_docs.py"
CAMPAIGN = "recipes/campaigns/bo_peers.yaml"
RESULTS = ROOT / "results" / "campaigns" / "bo_peers"
AT = [20, 50]
ABLATIONS = ROOT / "results" / "campaigns" / "bo_ablations"
DESIGN_SIZE = ROOT / "results" / "campaigns" / "bo_design_size"
HARTMANN6_AT_20 = ROOT / "results" / "campaigns" / "bo_hartmann6_at_20"
STARTUP = ROOT / "results" / "campaigns" / "bo_startup"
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
#: the kernel and start-up campaign's runs made again, each past its initial design
STARTUP_WITNESSED = {STARTUP / "hartmann6" / "rbf-sobol-7" / "seed-30": 9,
                     STARTUP / "branin" / "sobol-3" / "seed-11": 5}
#: the table's columns: each problem lists its configurations in this order in bo_startup.yaml
STARTUP_COLUMNS = ["Matern 5/2, 10 uniform points (recommended)", "Matern 5/2, 10 Sobol points",
                   "Matern 5/2, D + 1 Sobol points", "squared exponential, D + 1 Sobol points"]
#: the peers' cost of one ask is read off these runs (docs/peers.md)
ASK_PROBLEM, ASK_TRIAL = "hartmann6", 49
PEERS_WITNESSED = {RESULTS / ASK_PROBLEM / "optuna_tpe" / "seed-1": 2}

#: the fitted mode's targets (docs/bayesian.md): (problem, evaluations, the best f to reach)
TARGETS = [("branin", 50, 0.3985), ("hartmann6", 20, -2.95), ("hartmann6", 50, -3.31)]
RECOMMENDED, PEERS = "bayesian", ("optuna_gp", "optuna_tpe", "skopt_gp")
#: the six general methods of bo_peers.yaml; the others are the millirobot paper's configuration
GENERAL = ("random", "nelder_mead", RECOMMENDED, "optuna_tpe", "optuna_gp", "skopt_gp")
#: (problem, the paper's configuration, the fitted mode given the same start or prior)
PAPER_AGAINST_FITTED = [("millirobot-robot2", "bayesian-paper", RECOMMENDED),
                        ("millirobot-robot2-prior", "bayesian-paper-prior", "bayesian-prior")]


def _comparison(results: Path = RESULTS):
    members, missing = members_of_campaign(results)
    members, skipped = comparable(members, AT)
    return members, compare(members, missing + skipped)


def _computed(members, campaign: str) -> str:
    runs = len({m.report.run for m in members})
    return (f"Computed {date.today().isoformat()} from the {runs} runs of `{campaign}` on {machine()}, "
            f"{load_average()} when the table was written.")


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
    """Whether a campaign's recommended runs end where bo_peers' bayesian runs do:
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
    p_of = _p_values(comparison)
    rows, peers_there = [], []
    for problem, at, target in TARGETS:
        rank = ranks[(problem, at, RECOMMENDED)]
        finals = [m.report.best_so_far[-1] for m in members
                  if (m.problem, m.budget, m.optimiser) == (problem, at, RECOMMENDED)]
        reached = sum(-best <= target for best in finals)
        others = sorted(-best for best in finals if -best > target)
        rest = f"; {'the others' if reached else 'they'} end at {others[0]:.4g} .. {others[-1]:.4g}" if others else ""
        met = "yes" if -rank.median <= target else f"no, by {-rank.median - target:.2g}"
        regret = f"regret {rank.median_regret:.2g}; " if rank.median_regret is not None else ""
        rows.append(f"| {problem}, {at} evaluations: best <= {target:g} | {-rank.median:.5g} ({regret}IQR of the best "
                    f"{-rank.q75:.4g} .. {-rank.q25:.4g}) | {met}: {reached} of {len(finals)} runs reach it{rest} |")
        medians = {peer: -ranks[(problem, at, peer)].median for peer in PEERS if (problem, at, peer) in ranks}
        meeting = sum(median <= target for median in medians.values())
        peers_there.append(f"{problem} at {at}: " + ", ".join(f"{peer} {median:.5g}" for peer, median in medians.items())
                           + f" ({meeting} of {len(medians)} meet it)")
    ahead, behind, significant = [], [], []
    for (problem, at, name), rank in ranks.items():
        if name != RECOMMENDED:
            continue
        worse = [(peer, ranks[(problem, at, peer)]) for peer in PEERS if (problem, at, peer) in ranks
                 and ranks[(problem, at, peer)].median > rank.median]
        if not worse:
            ahead.append(f"{problem} at {at}")
        for peer, other in worse:
            p = p_of[(problem, at, frozenset((peer, RECOMMENDED)))]
            gap = f"{peer} on {problem} at {at} (by {other.median - rank.median:.2g}, p = {p:.2g})"
            behind.append(gap)
            significant += [gap] if p < 0.05 else []
    rows.append(f"| at 20 and 50 at least the median of {', '.join(PEERS)}, on every problem | at least level "
                f"with all three on {', '.join(ahead)}; behind {'; '.join(behind)} | {'no' if behind else 'yes'} |")
    seeds = ranks[(TARGETS[0][0], TARGETS[0][1], RECOMMENDED)].runs
    return "\n\n".join([
        _computed(members, CAMPAIGN),
        f"| target | measured (median of {seeds} seeds; scores are -f) | met |\n|---|---|---|\n" + "\n".join(rows),
        f"p: two-sided Mann-Whitney U over the {seeds} seeds. Of the {len(behind)} gaps to the peers, p < 0.05 in "
        f"{len(significant)}" + (f": {'; '.join(significant)}." if significant else "."),
        "The peers' medians of the best f at the same targets: " + "; ".join(peers_there) + "."])


def _records(member) -> list[dict]:
    return read_log(Path(member.report.run) / LOG_NAME).records


def _run_times(members) -> str:
    """When the runs were made, and each problem's wall clock from its first run's start to its
    last run's end, read off the logs' timestamps."""
    spans: dict[str, list[float]] = {}
    for member in members:
        records = _records(member)
        span = spans.setdefault(member.problem, [records[0]["t"], records[-1]["t"]])
        span[0], span[1] = min(span[0], records[0]["t"]), max(span[1], records[-1]["t"])
    first = min(start for start, _ in spans.values())
    last = max(end for _, end in spans.values())

    def utc(t: float) -> str:
        return datetime.fromtimestamp(t, timezone.utc).strftime("%Y-%m-%d %H:%M")

    return (f"The runs were made from {utc(first)} to {utc(last)} UTC; from its first run's start to its last "
            "one's end, " + ", ".join(f"{problem} took {(end - start) / 60:.1f} min"
                                      for problem, (start, end) in spans.items()) + ".")


def peers_table(members, comparison) -> str:
    runs = len({m.report.run for m in members})
    head = f"{_computed(members, CAMPAIGN)} {_run_times(members)}"
    left = [f"not compared: {run} ({why})" for run, why in comparison.skipped]
    return "\n\n".join([head, comparison_render.medians_side_by_side(comparison).strip(), *left])


def peers_findings(comparison) -> str:
    """What the peers' table shows: which general method leads each row and by how much, which of
    `bayesian`'s differences to each peer reach p < 0.05, and the paper's configuration against
    the fitted mode."""
    ranks = {(r.problem, r.budget, r.optimiser): r for r in comparison.ranks}
    p_of = _p_values(comparison)
    leads: dict[str, list[str]] = {}
    for problem, at in dict.fromkeys((r.problem, r.budget) for r in comparison.ranks):
        general = sorted((ranks[(problem, at, name)] for name in GENERAL if (problem, at, name) in ranks),
                         key=lambda r: -r.median)
        if len(general) < 2:
            continue
        first, second = general[:2]
        p = p_of[(problem, at, frozenset((first.optimiser, second.optimiser)))]
        leads.setdefault(first.optimiser, []).append(
            f"{problem} at {at} ({first.median:.5g} against {second.optimiser}'s {second.median:.5g}, p = {p:.2g})")
    ahead, behind = [], []
    for pair in comparison.pairs:
        if RECOMMENDED not in (pair.first, pair.second) or pair.p >= 0.05:
            continue
        other = pair.second if pair.first == RECOMMENDED else pair.first
        if other not in PEERS:
            continue
        ours, theirs = ranks[(pair.problem, pair.budget, RECOMMENDED)], ranks[(pair.problem, pair.budget, other)]
        (ahead if ours.median > theirs.median else behind).append(
            f"{other} on {pair.problem} at {pair.budget} ({ours.median:.5g} against {theirs.median:.5g}, "
            f"p = {pair.p:.2g})")
    paper = []
    for problem, theirs, ours in PAPER_AGAINST_FITTED:
        for at in AT:
            if (problem, at, theirs) in ranks and (problem, at, ours) in ranks:
                paper.append(f"{theirs} against {ours} on {problem} at {at}: {ranks[(problem, at, theirs)].median:.4g} "
                             f"against {ranks[(problem, at, ours)].median:.4g}, "
                             f"p = {p_of[(problem, at, frozenset((theirs, ours)))]:.2g}")
    return "\n".join([
        f"- The best median of the {len(GENERAL)} general methods ({', '.join(GENERAL)}) goes to {len(leads)} of "
        "them, each against the next one's: " + "; ".join(f"{name} on {', '.join(rows)}" for name, rows in leads.items())
        + ".",
        f"- Of {RECOMMENDED}'s differences to each of {', '.join(PEERS)}, those that reach p < 0.05 (two-sided "
        f"Mann-Whitney U): ahead of " + ("; ".join(ahead) or "none") + "; behind "
        + ("; ".join(behind) or "none") + ".",
        "- The millirobot paper's configuration against the fitted mode: " + "; ".join(paper) + "."])


def ask_cost_table(members) -> str:
    """Each optimiser's ask after ASK_TRIAL tells on ASK_PROBLEM, as the campaign's logs timed it."""
    seconds: dict[str, list[float]] = {}
    runs = 0
    for member in members:
        if (member.problem, member.budget) != (ASK_PROBLEM, AT[-1]):
            continue
        trial = next(r for r in _records(member) if r["type"] == "trial" and r.get("trial") == ASK_TRIAL)
        seconds.setdefault(member.optimiser, []).append(trial["ask_seconds"])
        runs += 1

    def ms(value: float) -> str:
        return f"{value * 1000:.3g} ms"

    rows = [f"| `{name}` | {ms(statistics.median(values))} | {ms(min(values))} .. {ms(max(values))} |"
            for name, values in sorted(seconds.items(), key=lambda item: statistics.median(item[1]))]
    seeds = max(len(values) for values in seconds.values())
    return "\n\n".join([
        f"Computed {date.today().isoformat()} from the {runs} runs of `{CAMPAIGN}` on {ASK_PROBLEM} at {AT[-1]} "
        f"evaluations, as the campaign timed each ask in its runs (`ask_seconds` of trial {ASK_TRIAL}), on "
        f"{machine()} shared with other work.",
        f"| optimiser | median of {seeds} seeds | fastest .. slowest |\n|---|---|---|\n" + "\n".join(rows)])


def startup_table(members, comparison, recommended_finals: dict) -> str:
    """Median best of each kernel and start-up on seeds 1-30, with each p-value against the
    recommended configuration; then which of those reach p < 0.05, counted."""
    campaign = "recipes/campaigns/bo_startup.yaml"
    order: dict[str, list[str]] = {}
    for r in load_campaign(ROOT / campaign, root=STARTUP).runs:
        labels = order.setdefault(r.problem, [])
        labels += [] if r.optimiser in labels else [r.optimiser]
    ranks = {(r.problem, r.budget, r.optimiser): r for r in comparison.ranks}
    p_of = _p_values(comparison)
    rows, significant, tests = [], [], 0
    for problem, labels in order.items():
        base = labels[0]
        for at in AT:
            if (problem, at, base) not in ranks:
                continue
            cells = [f"{ranks[(problem, at, base)].median:.4g}"]
            for label in labels[1:]:
                if (problem, at, label) not in ranks:  # its runs are not all complete yet
                    cells.append("")
                    continue
                rank, p = ranks[(problem, at, label)], p_of[(problem, at, frozenset((label, base)))]
                tests += 1
                cells.append(f"{rank.median:.4g} (p = {p:.2g})")
                if p < 0.05:
                    significant.append(f"{label} on {problem} at {at} ({rank.median:.4g} against "
                                       f"{ranks[(problem, at, base)].median:.4g}, p = {p:.2g})")
            rows.append(f"| {problem} | {at} | " + " | ".join(cells) + " |")
    seeds = max(r.runs for r in comparison.ranks)
    table = (f"| problem | trials | {' | '.join(STARTUP_COLUMNS)} |\n|{'---|' * (len(STARTUP_COLUMNS) + 2)}\n"
             + "\n".join(rows) + f"\n\nMedian best score of {seeds} seeds (-f, so higher is better); p: two-sided "
             "Mann-Whitney U against the recommended configuration. Labels in the runs: "
             + "; ".join(f"{problem}: {', '.join(labels)}" for problem, labels in order.items()) + ".")
    found = (f"{len(significant)} of the {tests} tests against the recommended configuration reach p < 0.05"
             + (f": {'; '.join(significant)}." if significant else "."))
    same = (f"Its runs of seeds 1-10 against bo_peers.yaml's `{RECOMMENDED}` runs of the same recipes and seeds: "
            f"{recommended_finals['same']} of {recommended_finals['runs']} end on the same best score"
            + ("." if recommended_finals["same"] == recommended_finals["runs"] else
               f"; the others differ: {', '.join(recommended_finals['differ'])}."))
    return "\n\n".join([_computed(members, campaign), table, found, same])


def main() -> None:
    if not RESULTS.exists():
        raise SystemExit(f"{RESULTS}: no runs; run bash recipes/campaigns/reproduce.sh first")
    members, comparison = _comparison()
    replace_section(DOC, "peers", peers_table(members, comparison), SCRIPT)
    replace_section(DOC, "peers-findings", peers_findings(comparison), SCRIPT)
    replace_section(PEERS_DOC, "ask-cost", ask_cost_table(members), SCRIPT)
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
    if STARTUP.exists():
        startup_members, startup = _comparison(STARTUP)
        replace_section(BAYESIAN, "startup", startup_table(
            startup_members, startup, _recommended_against_peers(startup_members, members)), SCRIPT)
        witness.write(ROOT / "recipes" / "campaigns" / "witness_startup.json", BAYESIAN, ["startup"], SCRIPT,
                      {run: {"campaign": "recipes/campaigns/bo_startup.yaml"} for run in STARTUP_WITNESSED}, ROOT,
                      STARTUP_WITNESSED)
    figures = RESULTS / "figures"
    for figure in sorted(figures.glob("*.png")) if figures.exists() else []:
        shutil.copy(figure, ROOT / "docs" / f"campaign_{figure.name}")
    witness.write(ROOT / "recipes" / "campaigns" / "witness.json", DOC, ["peers", "peers-findings"], SCRIPT,
                  {run: {"campaign": CAMPAIGN} for run in WITNESSED}, ROOT, WITNESSED)
    witness.write(ROOT / "recipes" / "campaigns" / "witness_peers.json", PEERS_DOC, ["ask-cost"], SCRIPT,
                  {run: {"campaign": CAMPAIGN} for run in PEERS_WITNESSED}, ROOT, PEERS_WITNESSED)
    targeted = {run: trials for run, trials in WITNESSED.items() if run.parent.name == RECOMMENDED}
    witness.write(ROOT / "recipes" / "campaigns" / "witness_bayesian.json", BAYESIAN, ["targets"], SCRIPT,
                  {run: {"campaign": CAMPAIGN} for run in targeted}, ROOT, targeted)


if __name__ == "__main__":
    main()
