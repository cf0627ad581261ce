"""The learner's sigma and eta_w by its own objective: the average cost per step (eq. 5-6) over
each run of `recipes/campaigns/biped_rates.yaml` (seeds 11-20), mean and 95 % t interval over the
seeds, lowest first. The paper gives neither rate; its acceptance seeds (1-10) are not used here.
Beside it, for information and not for the choice, how many of the seeds meet each of the
acceptance's two learning criteria (docs/biped.md): what the rates can and cannot buy.

Writes the table into docs/biped.md's generated section "rates", each run's figures beside it
(recipes/biped/rates.json, which tests/test_biped_rates.py renders again) and the witness of two
of its runs (recipes/biped/witness_rates.json, gaitctl/apps/witness.py).

    python recipes/biped/rates.py results/campaigns/biped_rates      # from the repository root
"""

from __future__ import annotations

import json
import sys
from datetime import date, datetime, timezone
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.apps import witness  # noqa: E402
from gaitctl.report.docsections import load_average, machine, replace_section  # noqa: E402
from gaitctl.report.intervals import format_interval, mean_ci  # noqa: E402
from gaitctl.runs.sources import read_run  # noqa: E402
from gaitctl.systems.biped.actor_critic import ActorCriticConfig  # noqa: E402
from gaitctl.systems.biped.analysis import CLEARANCE_BY, VELOCITY_BY  # noqa: E402
from gaitctl.systems.biped.report import learning_of  # noqa: E402

SCRIPT = "recipes/biped/rates.py"
CAMPAIGN = "recipes/campaigns/biped_rates.yaml"
FIGURES = ROOT / "recipes" / "biped" / "rates.json"


def _label(sigma: float, eta_w: float) -> str:
    return f"{sigma:g}, {eta_w:g}"


def _recipes_rates() -> str:
    """The rates every recipe runs: actor_critic's defaults (no recipe sets them)."""
    return _label(ActorCriticConfig().sigma, ActorCriticConfig().eta_w)


def _flag(met) -> bool | None:
    return None if met is None else bool(met)  # numpy's bool is no JSON


def per_run(folder: Path, root: Path = ROOT) -> dict:
    """Each run's figures, by its rates ({"sigma, eta_w": [run, ...]}), and when and where the
    campaign ran."""
    groups: dict[str, list[dict]] = {}
    started, ended, header = [], [], None
    for run_dir in sorted(folder.glob("flat/*/seed-*")):
        run = read_run(run_dir)
        if (run.state.last_end or {}).get("status") != "completed":
            continue  # still running, or stopped before its budget: the campaign has not made it yet
        learning, options = learning_of(run), run.recipe["optimiser"]
        header = header or run.header
        started.append(run.header["started"])
        ended.append(run.state.last_end["t"])
        shown = run_dir.resolve().relative_to(root.resolve()) if run_dir.resolve().is_relative_to(root.resolve()) else run_dir
        groups.setdefault(_label(options["sigma"], options["eta_w"]), []).append(
            {"run": Path(shown).as_posix(), "seed": learning.seed, "cost": float(np.mean(learning.costs)),
             "clears": _flag(learning.clears_by()), "on_target": _flag(learning.on_target_by())})
    if header is None:
        raise SystemExit(f"{folder}: no runs of {CAMPAIGN}; run python -m gaitctl campaign run {CAMPAIGN}")
    command = header["host"]["argv"].split("__main__.py", 1)[-1].strip()
    planned = folder / "campaign.json"  # the campaign's plan: how many runs it makes
    return {"runs": groups, "planned": len(json.loads(planned.read_text())["runs"]) if planned.exists() else None,
            "started": min(started),
            "ended": datetime.fromtimestamp(max(ended), timezone.utc).isoformat(timespec="seconds"),
            "revision": header["git"]["revision"][:7], "platform": header["host"]["platform"],
            "python": header["versions"]["python"], "command": f"python -m gaitctl {command}"}


def ranked(figures: dict) -> list[tuple[str, tuple[float, float, float]]]:
    """The rates with their mean cost and its 95 % interval, lowest mean first."""
    cis = {label: mean_ci([r["cost"] for r in runs]) for label, runs in figures["runs"].items()}
    return sorted(cis.items(), key=lambda item: item[1][0])


def _inside(best: float, values: set[float]) -> str:
    return "inside" if min(values) < best < max(values) else "at the edge of"


def table(figures: dict) -> str:
    """The rates' table, the lowest mean cost in bold, the recipes' rates named, and what it shows."""
    order, default = ranked(figures), _recipes_rates()
    lines = [f"| sigma (rad), eta_w | seeds | average cost per step, mean [95 %] | walking within {CLEARANCE_BY} "
             f"steps (seeds) | within 10 % of 1.0 rad/s by step {VELOCITY_BY:,} (seeds) |", "|---|---|---|---|---|"]
    for i, (label, ci) in enumerate(order):
        runs = figures["runs"][label]
        marks = [m for m, on in (("the lowest mean cost", i == 0), ("the recipes' rates", label == default)) if on]
        cells = [label + (f" ({', '.join(marks)})" if marks else ""), str(len(runs)),
                 format_interval(*ci, form="{:.4f}")]
        if i == 0:
            cells = [f"**{c}**" for c in cells]
        lines.append("| " + " | ".join(cells) + f" | {sum(bool(r['clears']) for r in runs)} | "
                     f"{sum(bool(r['on_target']) for r in runs)} |")
    (best, (mean, low, high)) = order[0]
    sigma, eta = (float(v) for v in best.split(", "))
    grid = [tuple(float(v) for v in label.split(", ")) for label in figures["runs"]]
    overlapping = [label for label, (_, lo, _) in order[1:] if lo <= high]
    rank = next((i + 1 for i, (label, _) in enumerate(order) if label == default), None)
    done = sum(len(runs) for runs in figures["runs"].values())
    where = "the grid" if figures.get("planned") in (None, done) else "the part of the grid run so far"
    said = [f"The lowest mean cost, {mean:.4f} [{low:.4f}, {high:.4f}], is at sigma {sigma:g} with eta_w {eta:g}: "
            f"{_inside(sigma, {s for s, _ in grid})} {where} in sigma ({min(s for s, _ in grid):g} - "
            f"{max(s for s, _ in grid):g}) and {_inside(eta, {e for s, e in grid if s == sigma})} it in eta_w at that "
            f"sigma ({min(e for s, e in grid if s == sigma):g} - {max(e for s, e in grid if s == sigma):g}).",
            f"Its 95 % interval overlaps those of {len(overlapping)} other rates"
            + (f" ({'; '.join(overlapping)})." if overlapping else ".")]
    if rank is None:
        said.append(f"The recipes' rates (sigma {default.replace(', ', ', eta_w ')}) are not in {where}.")
    elif rank > 1:
        m, lo, hi = dict(order)[default]
        said.append(f"The recipes' rates (sigma {default.replace(', ', ', eta_w ')}) rank {rank} of {len(order)}, "
                    f"{m:.4f} [{lo:.4f}, {hi:.4f}].")
    return "\n".join(lines) + "\n\n" + " ".join(said)


def section(figures: dict) -> str:
    done = sum(len(r) for r in figures["runs"].values())
    runs = f"The campaign's {done} runs" if figures["planned"] in (None, done) else \
        f"{done} of the campaign's {figures['planned']} runs"
    head = (f"{runs}: `{figures['command']}` at revision "
            f"{figures['revision']}, {figures['started'][:16].replace('T', ' ')} - "
            f"{figures['ended'][11:16]} UTC on {figures['platform']} (Python {figures['python']}); the table computed "
            f"{figures['computed']} by `python {SCRIPT}`.")
    return f"{head}\n\n{table(figures)}"


def main(folder: Path, root: Path = ROOT) -> None:
    doc = root / "docs" / "biped.md"
    figures = {**per_run(folder, root), "computed": date.today().isoformat()}
    replace_section(doc, "rates", section(figures), SCRIPT)
    FIGURES.write_text(json.dumps(figures, indent=1, sort_keys=True) + "\n")
    order = ranked(figures)
    default = _recipes_rates()
    # the lowest mean's first seed and the recipes' rates' (the same run when they agree)
    witnessed = {figures["runs"][label][0]["run"] for label in (order[0][0], default) if label in figures["runs"]}
    witness.write(root / "recipes" / "biped" / "witness_rates.json", doc, ["rates"], SCRIPT,
                  {root / run: {"campaign": CAMPAIGN} for run in sorted(witnessed)}, root)
    print(f"updated {doc}; {machine()}, {load_average()}")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "results/campaigns/biped_rates"))
