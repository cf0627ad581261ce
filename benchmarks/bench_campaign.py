"""A campaign one run after the other (--workers 1) against a local pool (--workers 2).

By default 4 optimisers x 6 seeds on the quick-start bump, 40 trials each; Bayesian
optimisation (fitted GP) gives each run enough work to matter. `--campaign FILE --seeds N`
times a campaign file of the project instead, with its first N seeds (run from the checkout,
whose relative paths the file names). Both executors run the same campaign in one process, in
alternating rounds, into fresh folders; their trial records must agree. `--dask` then runs it
once more on a dask.distributed LocalCluster and compares that too.
    nice -n 10 python benchmarks/bench_campaign.py [--rounds 1] [--workers 2]
    nice -n 10 python benchmarks/bench_campaign.py --campaign recipes/campaigns/bo_peers.yaml --seeds 2 --dask
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import textwrap
import time
from pathlib import Path

import yaml

from gaitctl.apps.campaign.execute import run_campaign
from gaitctl.apps.campaign.expand import load_campaign
from gaitctl.runs.log import LOG_NAME, read_log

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


def seconds(campaign_file: Path, root: Path, workers: int, scheduler: str | None = None) -> float:
    campaign = load_campaign(campaign_file, root=root)
    start = time.perf_counter()
    if run_campaign(campaign, workers=workers, scheduler=scheduler) != 0:
        raise SystemExit(f"the campaign in {root} did not complete")
    return time.perf_counter() - start


def trials(root: Path) -> dict[str, list]:
    return {str(p.parent.relative_to(root)): [(r["params"], r["score"]) for r in read_log(p).records
                                             if r["type"] == "trial"] for p in sorted(root.rglob(LOG_NAME))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--campaign", type=Path, help="a campaign file instead of the built-in one")
    parser.add_argument("--seeds", type=int, help="with --campaign: its first N seeds only")
    parser.add_argument("--dask", action="store_true", help="also on a LocalCluster of --workers processes")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(dir=Path.cwd()) as folder:
        campaign_file = Path(folder) / "bench.yaml"
        if args.campaign:
            spec = yaml.safe_load(args.campaign.read_text())
            if args.seeds:
                first = spec["seeds"]["start"] if isinstance(spec["seeds"], dict) else 0
                spec["seeds"] = ({"start": first, "count": args.seeds} if isinstance(spec["seeds"], dict)
                                 else spec["seeds"][: args.seeds])
            campaign_file.write_text(yaml.safe_dump(spec, sort_keys=False))
        else:
            campaign_file.write_text(textwrap.dedent(CAMPAIGN).lstrip())
        serial, pool = [], []
        for n in range(args.rounds):
            serial.append(seconds(campaign_file, Path(folder) / f"serial-{n}", 1))
            pool.append(seconds(campaign_file, Path(folder) / f"pool-{n}", args.workers))
            if trials(Path(folder) / f"serial-{n}") != trials(Path(folder) / f"pool-{n}"):
                raise SystemExit("the pool's trial records differ from the serial runs'")
        runs = len(load_campaign(campaign_file, root=Path(folder) / "x").runs)
        best_serial, best_pool = min(serial), min(pool)
        found = {"campaign": str(args.campaign or "built-in"), "runs": runs, "cores": os.cpu_count(),
                 "load_average": os.getloadavg(), "serial_s": serial, "pool_s": pool, "workers": args.workers,
                 "speed-up (serial / pool, best rounds)": round(best_serial / best_pool, 2)}
        if args.dask:
            from distributed import LocalCluster

            with LocalCluster(n_workers=args.workers, threads_per_worker=1, dashboard_address=None) as cluster:
                found["dask_s"] = seconds(campaign_file, Path(folder) / "dask", 1, scheduler=cluster.scheduler_address)
            found["dask records identical to serial"] = trials(Path(folder) / "dask") == trials(Path(folder) / "serial-0")
        print(json.dumps(found, indent=2))


if __name__ == "__main__":
    main()
