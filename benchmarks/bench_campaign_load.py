"""Expanding a shipped campaign (`load_campaign`: every run's recipe and profile validated),
with the YAML parse of a repeated text shared and with every text parsed again, side by side
in alternating rounds; the two must expand to the same runs.
    nice -n 10 python benchmarks/bench_campaign_load.py [--rounds 5] [--campaign FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from contextlib import contextmanager
from pathlib import Path

from gaitctl.apps.campaign.expand import load_campaign
from gaitctl.core import yamlsource

ROOT = Path(__file__).resolve().parents[1]


@contextmanager
def parsed_every_time():
    shared = yamlsource._parsed
    yamlsource._parsed = shared.__wrapped__  # the same parse, not remembered
    try:
        yield
    finally:
        yamlsource._parsed = shared


def seconds(path: Path) -> tuple[float, list[tuple]]:
    getattr(yamlsource._parsed, "cache_clear", lambda: None)()
    start = time.perf_counter()
    runs = load_campaign(path).runs
    return time.perf_counter() - start, [(r.problem, r.optimiser, r.seed, str(r.run_dir), r.overrides) for r in runs]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--campaign", type=Path, default=ROOT / "recipes" / "campaigns" / "bo_peers.yaml")
    args = parser.parse_args()
    os.chdir(ROOT)  # the campaign files name their recipes relative to the checkout
    seconds(args.campaign)  # imports every component module once, outside the timing
    shared, again = [], []
    for _ in range(args.rounds):
        t, runs = seconds(args.campaign)
        shared.append(t)
        with parsed_every_time():
            t, runs_again = seconds(args.campaign)
        again.append(t)
        if runs != runs_again:
            raise SystemExit("the two expansions differ")
    print(json.dumps({"campaign": str(args.campaign.relative_to(ROOT)), "runs": len(runs), "cores": os.cpu_count(),
                      "load_average": [round(x, 2) for x in os.getloadavg()],
                      "parse shared, median s": round(statistics.median(shared), 3),
                      "parsed every time, median s": round(statistics.median(again), 3),
                      "ratio (every time / shared)": round(statistics.median(again) / statistics.median(shared), 2)},
                     indent=2))


if __name__ == "__main__":
    main()
