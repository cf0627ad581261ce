"""gaitctl serve under load: a log followed as it grows equals the log read afresh, a long
run's answer is bounded, pages polling together cost one read, connections that never
finish a request are closed and hold nothing a genuine client needs, and only logs below
the folder are served."""

import json
import math
import os
import socket
import threading
from itertools import accumulate

from conftest import BASIC
from test_serve import _get, served  # noqa: F401 (a fixture)

import gaitctl.runs.log as runlog
from gaitctl.apps.serve.runs import CURVE_POINTS, TABLE_BLOCK
from gaitctl.core.recipe import load_recipe
from gaitctl.report.run import FollowedRun, load_run
from gaitctl.runs.repair import repair
from gaitctl.runs.runner import run


def _as_read_afresh(followed, run_dir):
    """What the followed run holds, beside the same log read whole by the report's reader."""
    fresh = load_run(run_dir)
    state, other = followed.state, fresh.state
    assert [dict(r) for r in followed.trials] == fresh.trials
    assert {t: [dict(r) for r in rs] for t, rs in state.attempts.items()} == other.attempts
    assert (state.best and dict(state.best)) == other.best and state.confirm == other.confirm
    assert (state.started, state.unresolved, state.elapsed) == (other.started, other.unresolved, other.elapsed)
    assert followed.summary == fresh.summary  # counts, best, curves, status, damage


def test_a_followed_log_equals_the_log_read_afresh_after_each_append_and_a_repair(
        tmp_path, write, served, monkeypatch):
    source, other = tmp_path / "source", tmp_path / "other"
    run(load_recipe(write(BASIC.replace("trials: 12", "trials: 30") + "confirm: {repeats: 2}\n")), source)
    run(load_recipe(write(BASIC.replace("trials: 12", "trials: 40").replace("seed: 4", "seed: 5"))), other)
    lines = (source / "log.jsonl").read_bytes().splitlines(keepends=True)
    parsed_from = []
    parse = runlog.parse_records
    monkeypatch.setattr(runlog, "parse_records", lambda data, offset, seq, *rest: parsed_from.append(offset) or
                        parse(data, offset, seq, *rest))
    index = served(tmp_path / "r").index
    run_dir = tmp_path / "r" / "live"
    run_dir.mkdir(parents=True)
    log = run_dir / "log.jsonl"

    def followed_from() -> int:
        """The byte the follower began parsing at, having checked what it holds against a fresh read."""
        parsed_from.clear()
        _, followed = index.load(run_dir)
        _as_read_afresh(followed, run_dir)
        return parsed_from[0]

    ends = list(accumulate(map(len, lines)))
    for stop in [ends[0], ends[1], ends[7] - 5, ends[7], ends[20], ends[-2], ends[-1]]:  # one mid-record
        end = log.stat().st_size if log.exists() else 0
        with open(log, "ab") as fh:
            fh.write(b"".join(lines)[end:stop])
        assert followed_from() == max((e for e in ends if e <= end), default=0)  # from the last whole record on

    log.write_bytes(b"".join(lines[:10] + lines[11:]))  # a record lost, in place: shorter than what was read
    assert followed_from() == 0 and "valid records" in index.load(run_dir)[1].summary.damaged
    repair(run_dir)  # the log replaced by a repaired one: another file
    assert followed_from() == 0 and index.load(run_dir)[1].summary.damaged is None
    with open(log, "r+b") as fh:  # cut back in place to its first nine records
        fh.truncate(ends[8])
    assert followed_from() == 0 and index.load(run_dir)[1].summary.trials < 5
    log.write_bytes((other / "log.jsonl").read_bytes())  # another log, longer, in place: its records differ
    assert followed_from() == 0 and index.load(run_dir)[1].summary.trials == 40
    with open(log, "ab") as fh:
        fh.write(b'{"seq":99,"t":1.0,"type":"tri')  # a record half written: nothing whole is new
    assert followed_from() == (other / "log.jsonl").stat().st_size


def test_pages_polling_together_after_an_append_cost_one_read(tmp_path, write, served, monkeypatch):
    run(load_recipe(write(BASIC.replace("trials: 12", "trials: 3000"))), tmp_path / "r" / "a")  # long to read
    index = served(tmp_path / "r").index
    version = index.since("a", "")["version"]
    with open(tmp_path / "r" / "a" / "log.jsonl", "ab") as fh:
        fh.write(b'{"seq":9000,"t":1.0,"type":"tri')  # the log changed: the next poll reads it
    reads, update = [], FollowedRun.update
    monkeypatch.setattr(FollowedRun, "update", lambda self: reads.append(self) or update(self))
    pages = 8
    together = threading.Barrier(pages)
    answers = []

    def poll():
        together.wait()
        answers.append(index.since("a", version))
    threads = [threading.Thread(target=poll) for _ in range(pages)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(reads) == 1 and len(answers) == pages
    assert all(a == answers[0] and a["base"] == version for a in answers)


def test_a_long_runs_answer_holds_its_last_trials_thinned_curves_and_exact_best_so_far(tmp_path, write, served):
    trials = 2 * CURVE_POINTS + 5
    run(load_recipe(write(BASIC.replace("trials: 12", f"trials: {trials}"))), tmp_path / "r" / "long")
    url = served(tmp_path / "r").url + "api/run?id=long"
    page = json.loads(_get(url)[1])
    fresh = load_run(tmp_path / "r" / "long").summary
    rows = page["trials_table"]
    assert TABLE_BLOCK <= len(rows) < 2 * TABLE_BLOCK and page["trials"] == trials
    assert [r["trial"] for r in rows] == list(range(trials - len(rows), trials)) == \
        list(range(page["trials_from"], trials))
    curve = page["curve"]
    assert len(curve["trial"]) <= CURVE_POINTS + 1 and curve["trial"][-1] == fresh.trial_index[-1]
    assert set(zip(curve["trial"], curve["score"])) <= set(zip(fresh.trial_index, fresh.scores))
    steps = dict(zip(curve["best_trial"], curve["best_so_far"]))
    drawn = list(accumulate((steps.get(t, -math.inf) for t in fresh.trial_index), max))  # as "hv" draws it
    assert drawn == fresh.best_so_far and len(steps) < len(fresh.trial_index) / 10


def _half_open(server):
    """A connection that sends part of a request and never the rest."""
    sock = socket.create_connection(server.server_address[:2], timeout=60)  # no test waits this long
    port = server.server_address[1]
    sock.sendall(f"GET /api/runs HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n".encode())
    return sock


def _closed_by_server(sock) -> bool:
    try:
        return sock.recv(1024) == b""
    except ConnectionResetError:
        return True


def test_a_half_open_connection_is_closed_after_the_timeout_and_holds_no_answering_thread(
        tmp_path, basic_recipe, served):
    run(load_recipe(basic_recipe), tmp_path / "r" / "a")
    server = served(tmp_path / "r", timeout=0.5, workers=2)
    held = [_half_open(server) for _ in range(5)]  # more than the threads that answer
    status, body = _get(server.url + "api/runs")
    assert status == 200 and json.loads(body)["runs"][0]["trials"] == 12
    for sock in held:
        assert sock.recv(1024) == b""  # the server closed it, having answered nothing
        sock.close()


def test_more_connections_than_the_cap_do_not_stop_a_client_once_they_close(tmp_path, basic_recipe, served):
    run(load_recipe(basic_recipe), tmp_path / "r" / "a")
    server = served(tmp_path / "r", timeout=60, connections=3)  # none times out while the test runs
    held = [_half_open(server) for _ in range(3)]
    refused = socket.create_connection(server.server_address[:2], timeout=60)
    assert refused.recv(1024).startswith(b"HTTP/1.1 503")  # at once, not after the others' timeout
    refused.close()
    for sock in held:
        sock.shutdown(socket.SHUT_WR)  # the client gives up on it
        assert _closed_by_server(sock)  # and the server has closed it, its place free
        sock.close()
    status, body = _get(server.url + "api/runs")
    assert status == 200 and json.loads(body)["runs"][0]["trials"] == 12


def test_a_linked_log_is_not_served_and_the_console_names_it(tmp_path, basic_recipe, served, capsys):
    run(load_recipe(basic_recipe), tmp_path / "r" / "a")
    run(load_recipe(basic_recipe), tmp_path / "elsewhere")
    for name, target in (("outside", tmp_path / "elsewhere" / "log.jsonl"), ("inside", tmp_path / "r" / "a" / "log.jsonl")):
        (tmp_path / "r" / name).mkdir()
        os.symlink(target, tmp_path / "r" / name / "log.jsonl")
    os.symlink(tmp_path / "elsewhere", tmp_path / "r" / "folder")  # a linked folder is not walked into either
    server = served(tmp_path / "r")
    for _ in range(2):
        assert [r["id"] for r in json.loads(_get(server.url + "api/runs")[1])["runs"]] == ["a"]
    assert _get(server.url + "api/run?id=outside")[0] == 404 and _get(server.url + "api/run?id=inside")[0] == 404
    told = capsys.readouterr().err.splitlines()
    assert sorted(told) == sorted(f"gaitctl serve: not serving {tmp_path / 'r' / name / 'log.jsonl'}: it is a link, "
                                  f"and only logs below {tmp_path / 'r'} are served" for name in ("inside", "outside"))
