"""gaitctl serve: the live view of the runs below a folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from .app import app
from .common import errors_to_exit_codes


@app.command()
@errors_to_exit_codes
def serve(
    results: Annotated[Path, typer.Argument(metavar="RESULTS_DIR", help="Folder of runs (and session summaries) "
                                                                      "to show.")] = Path("results"),
    port: Annotated[int, typer.Option("--port", "-p", min=0, max=65535, help="TCP port (0: any free one).")] = 8050,
    host: Annotated[str, typer.Option("--host", help="Address to listen on; anything but loopback needs "
                                                     "--token-file.")] = "127.0.0.1",
    token_file: Annotated[Optional[Path], typer.Option("--token-file", help="File holding the token a browser "
                                                                           "must give (?token=...); owner-only.")] = None,
) -> None:
    """Serve a live, read-only web page of the runs.

    Every run below RESULTS_DIR, updated live: status, best so
    far, ETA; per run the learning curve, trials, slice plots, parallel coordinates and the
    GP posterior of bayesian runs; sessions with their morning summaries."""
    from gaitctl.apps.serve.server import LiveView, is_loopback
    from gaitctl.core.errors import InputError
    from gaitctl.rigs.trackers.wire import load_token

    if not results.is_dir():
        raise InputError(f"{results}: no such folder (RESULTS_DIR holds the run directories to show)")
    token = load_token(token_file, "the serve token file (--token-file)") if token_file is not None else None
    try:
        server = LiveView(results, host, port, token)
    except OSError as exc:
        raise InputError(f"--host {host} --port {port}: cannot listen there ({exc.strerror})") from None
    address = server.url + (f"?token=..." if token else "")
    typer.echo(f"serving {results} at {address}" + ("" if is_loopback(host) else " (token required)"))
    typer.echo("read-only; Ctrl-C stops it", err=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
