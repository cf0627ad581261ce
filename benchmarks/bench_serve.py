"""`gaitctl serve` on a long run: a valid ~100 MB log (151,309 trials of a function robot,
records written with the log's own encoder and CRC), served by `python -m gaitctl serve` in a
process of its own.

Measured: the first /api/runs and /api/run (time, bytes); then, for --rounds rounds, one
trial appended and the next poll of each (a page holding the run's previous version); eight
pages polling at once after an append; the server's peak RSS; then --half-open connections
that send part of a request and never finish it, a genuine client served meanwhile, and when
the server closed each of them (its timeout is 10 s).
    python benchmarks/bench_serve.py [--trials 151309] [--rounds 5] [--half-open 800]
"""

from __future__ import annotations

import argparse
import http.client
import json
import random
import re
import resource
import selectors
import socket
import statistics
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path

from gaitctl.core.recipe import load_recipe
from gaitctl.runs.log import LOG_NAME, encode_record, read_log
from gaitctl.runs.runner import run

RECIPE = """
name: serve-bench
seed: 1
robot: {kind: function, target: "gaitctl.systems.functions.objectives:gaussian_bump"}
space:
  dimensions:
    x: {low: 0, high: 1, unit: mm}
    y: {low: 0, high: 1, step: 0.1}
    z: {low: 0, high: 1, unit: mm}
    gait: [trot, pace]
optimiser: {kind: random}
budget: {trials: 1000000}
"""


class Grower:
    """Appends trials as the runner writes them (a trial_start and a trial record), after a
    real run's header, with the seq, time, trial number, parameters and score of each."""

    def __init__(self, run_dir: Path):
        records = read_log(run_dir / LOG_NAME).records
        self.log = run_dir / LOG_NAME
        self.start, self.trial = (next(r for r in records if r["type"] == t) for t in ("trial_start", "trial"))
        header = records[0]
        header["recipe"]["budget"]["trials"] = 1_000_000  # a run that goes on
        self.log.write_bytes(encode_record(header))  # the header alone: the run is unfinished
        self.seq, self.index, self.t = 1, 0, records[0]["t"]
        self.rng = random.Random(1)

    def lines(self, trials: int) -> bytes:
        out = []
        for _ in range(trials):
            params = {"x": self.rng.random(), "y": self.rng.randrange(11) / 10, "z": self.rng.random(),
                      "gait": self.rng.choice(["trot", "pace"])}
            score = self.rng.random()
            for template in (self.start, self.trial):
                self.t += 0.001
                record = {**template, "seq": self.seq, "t": round(self.t, 6), "trial": self.index, "params": params}
                if template is self.trial:
                    record.update(score=score, repeats=[{**template["repeats"][0], "score": score,
                                                         "observations": {"truth": score, "stride_mm": 3.7 * score}}])
                out.append(encode_record(record))
                self.seq += 1
            self.index += 1
        return b"".join(out)

    def append(self, trials: int) -> None:
        with open(self.log, "ab") as fh:
            fh.write(self.lines(trials))


def build(folder: Path, trials: int) -> Grower:
    recipe = folder / "recipe.yaml"
    recipe.write_text(textwrap.dedent(RECIPE).replace("1000000", "3"))  # a header and trials to copy
    run(load_recipe(recipe), folder / "runs" / "long")
    grower = Grower(folder / "runs" / "long")
    for _ in range(trials // 10_000):
        grower.append(10_000)
    grower.append(trials % 10_000)
    return grower


def serve(root: Path) -> tuple[subprocess.Popen, str]:
    server = subprocess.Popen([sys.executable, "-m", "gaitctl", "serve", str(root), "--port", "0"],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    line = server.stdout.readline()  # "serving ROOT at http://127.0.0.1:PORT/"
    return server, re.search(r"http://([\d.]+):(\d+)/", line).groups()


def get(address: tuple[str, str], path: str) -> tuple[float, bytes]:
    start = time.perf_counter()
    connection = http.client.HTTPConnection(address[0], int(address[1]), timeout=600)
    connection.request("GET", path)
    answer = connection.getresponse()
    body = answer.read()
    connection.close()
    assert answer.status == 200, (answer.status, body[:200])
    return time.perf_counter() - start, body


def peak_rss_mb(pid: int) -> float:
    status = Path(f"/proc/{pid}/status").read_text()
    return int(re.search(r"VmHWM:\s+(\d+) kB", status).group(1)) / 1024


def polls(address, grower: Grower, rounds: int) -> None:
    _, body = get(address, "/api/run?id=long")
    version = json.loads(body)["version"]
    runs, changes, sizes = [], [], []
    for _ in range(rounds):
        grower.append(1)
        seconds, _ = get(address, "/api/runs")
        runs.append(seconds)
        seconds, body = get(address, f"/api/run?id=long&version={version}")
        changes.append(seconds)
        sizes.append(len(body))
        version = json.loads(body)["version"]
    print(f"after one appended trial, next /api/runs: median {statistics.median(runs):.3f} s (max {max(runs):.3f})")
    print(f"  next /api/run of a page holding the last version: median {statistics.median(changes):.3f} s, "
          f"{statistics.median(sizes):,.0f} bytes")
    grower.append(1)
    pages, times = 8, []

    def page():
        times.append(get(address, f"/api/run?id=long&version={version}")[0])
    threads = [threading.Thread(target=page) for _ in range(pages)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    print(f"{pages} pages polling at once after an append: slowest answer {max(times):.3f} s")


def half_open(address, count: int) -> None:
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (min(hard, max(soft, count + 100)), hard))
    partial = f"GET /api/runs HTTP/1.1\r\nHost: {address[0]}:{address[1]}\r\n".encode()  # no blank line: unfinished
    opened, selector = {}, selectors.DefaultSelector()
    for _ in range(count):
        sock = socket.create_connection((address[0], int(address[1])))
        sock.sendall(partial)
        opened[sock] = time.monotonic()
        selector.register(sock, selectors.EVENT_READ)
    seconds, _ = get(address, "/api/runs")
    print(f"{count} half-open connections held; a genuine /api/runs meanwhile: {seconds:.3f} s")
    closed = []
    while opened:
        for key, _ in selector.select(timeout=60):
            sock = key.fileobj
            try:
                data = sock.recv(1024)
            except ConnectionResetError:
                data = b""
            assert data == b"", data  # the server answers none of them
            closed.append(time.monotonic() - opened.pop(sock))
            selector.unregister(sock)
            sock.close()
    print(f"  all {count} closed by the server, {min(closed):.2f} - {max(closed):.2f} s after each was opened")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trials", type=int, default=151_309)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--half-open", type=int, default=800)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(dir=Path.cwd()) as folder:
        folder = Path(folder)
        grower = build(folder, args.trials)
        size = grower.log.stat().st_size
        print(f"log: {grower.index:,} trials, {size / 1e6:.1f} MB")
        server, address = serve(folder / "runs")
        try:
            seconds, body = get(address, "/api/runs")
            print(f"cold /api/runs: {seconds:.2f} s, peak RSS {peak_rss_mb(server.pid):.0f} MB")
            seconds, body = get(address, "/api/run?id=long")
            print(f"first /api/run: {seconds:.2f} s, {len(body):,} bytes")
            polls(address, grower, args.rounds)
            print(f"server's peak RSS: {peak_rss_mb(server.pid):.0f} MB")
            if args.half_open:
                half_open(address, args.half_open)
        finally:
            server.terminate()
            server.wait()


if __name__ == "__main__":
    main()
