"""Report time on a 10,000-trial log: extraction alone, and the whole `gaitctl report`
command (start-up, table, learning-curve PNG) as a user runs it.
    python benchmarks/bench_report.py [--trials 10000] [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_runner import runner_seconds

from gaitctl.report import extract


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trials", type=int, default=10_000)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(dir=Path.cwd()) as folder:
        folder = Path(folder)
        runner_seconds(folder, args.trials)
        run_dir = folder / "run"
        size = (run_dir / "log.jsonl").stat().st_size
        extraction, command = [], []
        for _ in range(args.rounds):
            start = time.perf_counter()
            report = extract(run_dir)
            extraction.append(time.perf_counter() - start)
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "gaitctl", "report", str(run_dir), "--format", "md"],
                           check=True, capture_output=True)
            command.append(time.perf_counter() - start)
    print(f"log: {report.trials} trials, {size / 1e6:.1f} MB; rounds: {args.rounds}")
    print(f"extract (parse + CRC + summary): median {statistics.median(extraction):.3f} s")
    print(f"gaitctl report --format md (with PNG): median {statistics.median(command):.3f} s "
          f"(min {min(command):.3f}, max {max(command):.3f})")


if __name__ == "__main__":
    main()
