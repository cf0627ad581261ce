"""The gaitctl command line. Commands are thin: they parse, call the library, and turn its
errors into messages and exit codes (0 ok, 1 runtime failure, 2 bad input, 75 busy,
130 interrupted, 143 terminated). `--debug` shows the traceback behind an error."""

from __future__ import annotations

from . import campaigns, imports, reports, rigs, runs, serve, sessions  # noqa: F401 - they register their commands
from .app import app


def main() -> None:
    app(prog_name="gaitctl")
