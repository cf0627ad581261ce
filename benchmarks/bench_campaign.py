"""A campaign one run after the other (--workers 1) against a local pool (--workers 2).

4 optimisers x 6 seeds on the quick-start bump, 40 trials each; Bayesian optimisation (fitted
GP) gives each run enough work to matter. Both executors run the same campaign in one process,
in alternating rounds, into fresh folders; their trial records must agree.
    nice -n 10 python benchmarks/bench_campaign.py [--rounds 1] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import textwrap
import time
from pathlib import Path

from gaitctl.campaign.execute import run_campaign
from gaitctl.campaign.expand import load_campaign
from gaitctl.runlog import LOG_NAME, read_log

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = f"""
name: bench
problems:
  - recipe: {ROOT / "recipes" / "quickstart.yaml"}
    name: bump
    set: {{measure.repeats: 1, confirm.repeats: 0}}
optimisers:
  - {{kind: random}}
  - {{kind: nelder_mead, patience: null}}
  - {{name: bo-fitted, kind: bayesian, initial_design: 5}}
  - {{name: bo-observed, kind: bayesian, initial_design: 5, incumbent: observed}}
seeds: {{start: 1, count: 6}}
evaluations: 40
"""


def seconds(campaign_file: Path, root: Path, workers: int) -> float:
    campaign = load_campaign(campaign_file, root=root)
    start = time.perf_counter()
    if run_campaign(campaign, workers=workers) != 0:
        raise SystemExit(f"the campaign in {root} did not complete")
    return time.perf_counter() - start


def trials(root: Path) -> dict[str, list]:
    return {str(p.parent.relative_to(root)): [(r["params"], r["score"]) for r in read_log(p).records
                                             if r["type"] == "trial"] for p in sorted(root.rglob(LOG_NAME))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        campaign_file = Path(folder) / "bench.yaml"
        campaign_file.write_text(textwrap.dedent(CAMPAIGN).lstrip())
        serial, pool = [], []
        for n in range(args.rounds):
            serial.append(seconds(campaign_file, Path(folder) / f"serial-{n}", 1))
            pool.append(seconds(campaign_file, Path(folder) / f"pool-{n}", args.workers))
            if trials(Path(folder) / f"serial-{n}") != trials(Path(folder) / f"pool-{n}"):
                raise SystemExit("the pool's trial records differ from the serial runs'")
        runs = len(load_campaign(campaign_file, root=Path(folder) / "x").runs)
        best_serial, best_pool = min(serial), min(pool)
        print(json.dumps({"runs": runs, "cores": os.cpu_count(), "load_average": os.getloadavg(),
                          "serial_s": serial, "pool_s": pool, "workers": args.workers,
                          "speed-up (serial / pool, best rounds)": round(best_serial / best_pool, 2)}, indent=2))


if __name__ == "__main__":
    main()
