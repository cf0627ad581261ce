"""Sessions below the folder, each with its morning summary (summary.json, as written by
`gaitctl session run`), newest first."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

SUMMARY = "summary.json"


def sessions(root: Path) -> list[dict[str, Any]]:
    found = []
    for path in Path(root).rglob(SUMMARY):
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            continue  # being written right now: the next poll reads it whole
        if not isinstance(data, dict) or "runs" not in data:
            continue
        found.append({"folder": str(path.parent), "name": data.get("name", path.parent.name),
                      "rig": data.get("rig", ""), "started": data.get("started", ""), "ended": data.get("ended", ""),
                      "window": data.get("window", ""), "needs_attention": bool(data.get("needs_attention")),
                      "runs": [{k: o.get(k) for k in ("job", "outcome", "reason", "trials", "budget", "best", "run_dir")}
                               for o in data["runs"]]})
    return sorted(found, key=lambda s: s["started"], reverse=True)
