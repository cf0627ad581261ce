"""gaitctl serve sends a page only what changed in the run it holds: the page's version
patched with every answer while the log grows is the whole run as a reload would show it."""

import json
import math
from importlib.resources import files
from itertools import accumulate

import pytest
import test_biped_runs
from conftest import BASIC
from test_serve import ARGS, CHROMIUM, _get, need_chromium, served  # noqa: F401 (a fixture)

from gaitctl.apps.serve.delta import changes, same
from gaitctl.core.recipe import load_recipe
from gaitctl.runs.runner import run


def _patched(held: dict, change: dict) -> dict:
    """What static/app.js `patch` does, on the answers as parsed."""
    for key in change.get("drop", []):
        del held[key]
    held.update(change.get("set", {}))
    for key, (start, items) in change.get("splice", {}).items():
        held[key] = held[key][:start] + items
    for key, inner in change.get("within", {}).items():
        _patched(held[key], inner)
    return held


CASES = [
    ({"rows": [1, 2, 3], "n": 3}, {"rows": [1, 2, 3, 4], "n": 4}),
    ({"rows": [0, 1, 3, 4]}, {"rows": [0, 1, 2, 3, 4]}),  # a trial that finished out of order
    ({"rows": [0, 1, 2, 3]}, {"rows": [0, 1]}),  # a log cut back by a repair
    ({"best": {"trial": 1, "score": 0.5}, "confirm": None}, {"best": {"trial": 4, "score": 0.7}, "confirm": {"n": 3}}),
    ({"best": {"trial": 1}, "gone": 1}, {"best": None, "new": [1]}),
    ({"curve": {"x": [0, 1], "y": [2, 3]}, "k": 1}, {"curve": {"x": [0, 1, 2], "y": [2, 4, 5]}, "k": 1}),
    ({"rows": [{"x": 1}], "flag": 1}, {"rows": [{"x": True}], "flag": True}),  # equal to Python, not to the page
]


@pytest.mark.parametrize("old, new", CASES)
def test_changes_turn_the_old_answer_into_the_new(old, new):
    held = json.loads(json.dumps(old))
    assert _patched(held, json.loads(json.dumps(changes(old, new)))) == new
    assert changes(new, new) == {}


def test_the_page_applies_changes_as_the_server_takes_them():
    need_chromium()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        page = browser.new_page()
        page.add_script_tag(content=(files("gaitctl.apps.serve") / "static" / "app.js").read_text())
        for old, new in CASES:
            change = json.loads(json.dumps(changes(old, new)))
            assert page.evaluate("([held, change]) => { patch(held, change); return held; }", [old, change]) == new
        browser.close()


def test_values_the_page_cannot_tell_apart_are_not_sent_again():
    assert same(1, 1.0) and same(math.nan, math.inf)  # 1 and 1.0 are one JSON number; non-finite ones are null
    assert not same(True, 1) and not same({"a": 1}, {"a": 2}) and not same([1], [1, 2])
    assert changes({"curve": [0.1, math.nan]}, {"curve": [0.1, math.nan, 0.3]}) == {"splice": {"curve": [2, [0.3]]}}


def _grow(source, target, stops):
    """Replays SOURCE's log into TARGET, stopping at each byte offset in `stops` (some inside
    a record, as a reader finds a log being appended)."""
    data = (source / "log.jsonl").read_bytes()
    target.mkdir(parents=True)
    for stop in stops:
        with open(target / "log.jsonl", "r+b" if (target / "log.jsonl").exists() else "wb") as fh:
            fh.seek(0, 2)
            fh.write(data[fh.tell():stop])
        yield


@pytest.mark.parametrize("recipe", ["biped", "random"])
def test_a_growing_run_is_sent_as_its_new_trials_and_what_moved(tmp_path, write, served, recipe):
    if recipe == "biped":  # an online learner: its recent mean and moving-mean curve slide over the trials
        path = test_biped_runs.write(tmp_path, trials=130)
    else:  # best so far, the best trial and a confirmation at the end
        path = write(BASIC.replace("trials: 12", "trials: 30") + "confirm: {repeats: 2}\n")
    run(load_recipe(path), tmp_path / "source")
    lines = (tmp_path / "source" / "log.jsonl").read_bytes().splitlines(keepends=True)
    ends = list(accumulate(map(len, lines)))
    stops = sorted({*ends[1:len(ends):len(ends) // 23], ends[5] + 7, ends[40] - 3, ends[-1]})  # some mid-record
    url = served(tmp_path / "results").url + "api/run?id=live"

    def answer(version=""):
        status, body = _get(url + "&version=" + version)
        assert status == 200, body
        return json.loads(body), len(body)

    held, rows_held = None, 0
    for _ in _grow(tmp_path / "source", tmp_path / "results" / "live", stops):
        got, size = answer(held["version"] if held else "")
        if held is None:
            assert "trials_table" in got  # the first load is the whole run
            held = got
        elif "unchanged" not in got:
            assert got["base"] == held["version"] and got["id"] == "live"
            start, rows = got["changes"].get("splice", {}).get("trials_table", (rows_held, []))
            assert start == rows_held  # only the trials that are new
            held = _patched(held, got["changes"])
        full, full_size = answer()
        assert held == full
        rows_held = len(held["trials_table"])
        if rows_held >= 25 and "changes" in got:
            assert size < full_size / 3  # the whole run grows with its trials; a change does not
    assert rows_held == load_recipe(path).recipe.budget.trials
    assert held["status"] == "completed" and (held["recent"] or held["confirm"])


def test_a_rewritten_log_another_runs_version_or_a_forgotten_one_get_what_a_reload_shows(
        tmp_path, basic_recipe, served):
    for name in ("a", "b"):
        run(load_recipe(basic_recipe), tmp_path / "r" / name)
    url = served(tmp_path / "r").url + "api/run?id="
    held = json.loads(_get(url + "a")[1])
    other = json.loads(_get(url + "b")[1])["version"]
    log = tmp_path / "r" / "a" / "log.jsonl"
    lines = log.read_bytes().splitlines(keepends=True)
    log.write_bytes(b"".join(lines[:9]))  # rewritten with fewer trials, as a repair may leave it
    got = json.loads(_get(url + "a&version=" + held["version"])[1])
    full = json.loads(_get(url + "a")[1])
    assert _patched(held, got["changes"]) == full and len(full["trials_table"]) < 12
    assert json.loads(_get(url + "a&version=" + other)[1]) == full  # b's version: a's whole run
    assert json.loads(_get(url + "a&version=12345-678")[1]) == full
