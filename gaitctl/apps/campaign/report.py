"""A campaign's runs labelled by its manifest, for the comparison report (`report.comparison`)."""

from __future__ import annotations

from pathlib import Path

from gaitctl.core.errors import InputError, Problem
from gaitctl.report.comparison import Member, members_of_runs
from gaitctl.report.extract import find_runs
from gaitctl.report.run import load_run
from gaitctl.runs.log import LOG_NAME

from .execute import read_manifest
from .expand import MANIFEST


def members_of_campaign(root: Path) -> tuple[list[Member], list[tuple[str, str]]]:
    """The runs ROOT/campaign.json lists, labelled as the campaign named them, and the runs it
    lists that have no log yet; a folder without a manifest is labelled by its runs' logs."""
    manifest = read_manifest(root)
    if manifest is None:
        if not Path(root).is_dir():
            raise InputError(Problem(str(root), f"no such folder (expected a campaign's root, with {MANIFEST})"))
        return members_of_runs(find_runs(root)), []
    members, missing = [], []
    for entry in manifest["runs"]:
        run_dir = Path(root) / entry["run"]
        if not (run_dir / LOG_NAME).is_file():
            missing.append((str(run_dir), "not started"))
            continue
        members.append(_member(entry, run_dir))
    return members, missing


def members_of(run_dirs: list[Path]) -> list[Member]:
    """Any runs, for `report --compare`: those below a campaign's root labelled by its manifest,
    as `campaign report` labels them; the others by their logs."""
    members: dict[Path, Member] = {}
    manifests: dict[Path, dict] = {}
    for run_dir in run_dirs:
        root = _campaign_root(Path(run_dir))
        if root is None:
            continue
        manifest = manifests.setdefault(root, read_manifest(root))
        entry = next((e for e in manifest["runs"] if (root / e["run"]).resolve() == Path(run_dir).resolve()), None)
        if entry is not None:
            members[Path(run_dir)] = _member(entry, Path(run_dir))
    others = [Path(d) for d in run_dirs if Path(d) not in members]
    members.update(zip(others, members_of_runs(others)))
    return [members[Path(d)] for d in run_dirs]


def _campaign_root(run_dir: Path) -> Path | None:
    for folder in run_dir.resolve().parents:
        if (folder / MANIFEST).is_file():
            return folder
    return None


def _member(entry: dict, run_dir: Path) -> Member:
    return Member(entry["problem"], entry["optimiser"], entry["budget"], entry["seed"], entry["optimum"],
                  load_run(run_dir).summary)
