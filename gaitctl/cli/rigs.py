"""gaitctl rig check."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from . import rig_app
from .common import errors_to_exit_codes


@rig_app.command("check")
@errors_to_exit_codes
def rig_check(
    profile: Annotated[Path, typer.Argument(metavar="PROFILE", help="Hardware profile YAML file.")],
    actuate: Annotated[bool, typer.Option("--actuate", help="Also move: two gentle coil periods, or the servos "
                                                            "to their rest pose.")] = False,
) -> None:
    """Open the rig's link, read what the hardware says about itself, compare it with the
    profile and connect its tracker. Moves nothing unless --actuate. Exit 0 when every check
    passes, 1 when one fails, 2 for a bad profile, 75 when a run holds the rig."""
    from ..riglock import rig_lock
    from ..rigcheck import check_rig

    with rig_lock(profile, holder="gaitctl rig check"):
        _, checks = check_rig(profile, actuate=actuate)
    width = max(len(c.what) for c in checks)
    for check in checks:
        typer.echo(f"{'ok ' if check.ok else 'FAIL'} {check.what:<{width}}  {check.detail}")
    raise typer.Exit(0 if all(c.ok for c in checks) else 1)
