"""A campaign's runs labelled by its manifest, for the comparison report (`report.comparison`)."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError, Problem
from ..report.comparison import Member, members_of_runs
from ..report.extract import find_runs
from ..report.run import load_run
from ..runlog import LOG_NAME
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
        run = load_run(run_dir)
        members.append(Member(entry["problem"], entry["optimiser"], entry["budget"], entry["seed"], entry["optimum"],
                              run.summary))
    return members, missing
