"""The live view's overview of a night's work, in headless chromium: runs grouped by campaign
and session, the running first, a filter kept in the URL, the status in the tab's title, no
column pushed out of a 1,280 px window; and a run of 48 parameters drawn a page of 8 at a time."""

import json
import os
import statistics
from pathlib import Path

import pytest
from conftest import BASIC, ROOT
from test_serve import ARGS, BAYESIAN, CHROMIUM, _get, need_chromium, served  # noqa: F401 (a fixture)

from gaitctl.core.recipe import load_recipe
from gaitctl.runs.log import LOCK_NAME, LOG_NAME
from gaitctl.runs.runner import run
from gaitctl.systems.functions.robot import TargetError

WIDE = """
name: arm48
seed: 3
robot: {kind: function, target: "helpers:three_matter"}
space:
  dimensions:
%s
optimiser: {kind: random}
budget: {trials: 60}
""" % "\n".join(f"    x{i:02d}: {{low: 0, high: 1}}" for i in range(48))
LONG = "hartmann6-noisy-six-dimensions-with-a-long-problem-name-as-campaigns-make-them"


def _fake_running(run_dir: Path, trials: int) -> None:
    """A run whose process is alive: its log cut after its first trials, its lock naming a live pid (ours)."""
    log = run_dir / LOG_NAME
    lines = log.read_bytes().splitlines(keepends=True)
    ends = [i for i, line in enumerate(lines) if json.loads(line)["type"] == "trial"]
    log.write_bytes(b"".join(lines[:ends[trials - 1] + 1]))
    (run_dir / LOCK_NAME).write_text(str(os.getpid()))


def _campaign(folder: Path, name: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "campaign.json").write_text(json.dumps({"campaign": name, "source": "campaign.yaml", "runs": []}))


@pytest.fixture
def night(tmp_path, write, monkeypatch):
    """results/ as a user's: two campaigns, a session's run, and loose runs (one running, one failed)."""
    from gaitctl.apps.session import summary

    monkeypatch.chdir(tmp_path)  # served as `results`, the way a user starts it
    results = Path("results")
    _campaign(results / "bo_peers", "bo_peers")
    for seed in (1, 2):
        recipe = write(BASIC.replace("name: basic", "name: branin").replace("seed: 4", f"seed: {seed}"), f"b{seed}.yaml")
        run(load_recipe(recipe), results / "bo_peers" / LONG / "random" / f"seed-{seed}")
    _campaign(results / "wide", "soft-arm-wide")
    run(load_recipe(write(WIDE, "wide.yaml")), results / "wide" / "cpg" / "random" / "seed-1")
    bench = results / "bench" / "bayesian" / "seed-4"
    finished = run(load_recipe(write(BAYESIAN, "bo.yaml")), bench)
    summary.write(results / "sessions" / "2026-12-14" / "bench-overnight", {
        "name": "bench-overnight", "rig": "hardware_profiles/bench.yaml", "started": "2026-12-14T22:00:00",
        "ended": "2026-12-14T22:41:07", "window": "22:00-06:00", "exit_code": 0},
        [{"job": "bo.yaml (seed 4)", "outcome": "completed", "reason": finished.reason, "trials": 12, "budget": 12,
          "best": finished.best, "run_dir": str(bench)}])  # relative to the folder the session ran in
    for name in ("a", "b"):
        run(load_recipe(write(BASIC, "basic.yaml")), results / "millirobot" / name / "seed-1")
    _fake_running(results / "millirobot" / "b" / "seed-1", trials=5)
    with pytest.raises(TargetError):  # the user's target raised: the run ends failed
        run(load_recipe(write(BASIC.replace("helpers:bump", "helpers:explodes"), "bad.yaml")),
            results / "millirobot" / "c" / "seed-1")
    return results


def _eta_squared(rows: list[dict], name: str) -> float:
    """The share of the score's variance that fifths of the trials in order of `name` explain."""
    rows = sorted(rows, key=lambda r: r[name])
    bins: dict[int, list[float]] = {}
    for i, r in enumerate(rows):
        bins.setdefault(5 * i // len(rows), []).append(r["score"])
    mean = statistics.fmean(r["score"] for r in rows)
    total = sum((r["score"] - mean) ** 2 for r in rows)
    return sum(len(b) * (statistics.fmean(b) - mean) ** 2 for b in bins.values()) / total


GROUPS = "[...document.querySelectorAll('#runs tbody.group')].filter(b => !b.hidden).map(b => " \
         "[b.dataset.kind, [...b.querySelectorAll('tr.run')].map(r => r.dataset.id)])"
VISIBLE = "[...document.querySelectorAll('#runs tbody.group:not([hidden]) tr.run')].map(r => r.dataset.id)"
FITS = "document.documentElement.scrollWidth <= 1280"


def test_the_overview_groups_orders_filters_and_titles_a_nights_runs(night, served):
    need_chromium()
    from playwright.sync_api import sync_playwright

    server = served(night)
    statuses = {r["id"]: r["status"] for r in json.loads(_get(server.url + "api/runs")[1])["runs"]}
    assert statuses["millirobot/b/seed-1"] == "running" and statuses["millirobot/c/seed-1"] == "failed"
    shots = ROOT / os.environ.get("GAITCTL_SCREENSHOTS", night.absolute().parent)  # relative: from the repository's root
    errors = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        page.set_default_timeout(120_000)  # loading plotly on a loaded machine
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.goto(server.url)
        page.wait_for_selector("#runs tbody.group tr.run")
        # the group with the running run first, its running run first (the path puts it second)
        assert page.evaluate(GROUPS) == [
            ["loose", ["millirobot/b/seed-1", "millirobot/a/seed-1", "millirobot/c/seed-1"]],
            ["campaign", [f"bo_peers/{LONG}/random/seed-1", f"bo_peers/{LONG}/random/seed-2"]],
            ["campaign", ["wide/cpg/random/seed-1"]],
            ["session", ["bench/bayesian/seed-4"]]]
        heads = page.eval_on_selector_all("#runs tr.group-head", "rows => rows.map(r => r.innerText)")
        assert "bo_peers" in heads[1] and "2 runs" in heads[1] and "soft-arm-wide" in heads[2]
        assert "bench-overnight" in heads[3] and "1 running" in heads[0]
        assert page.title() == "1 running · 1 failed — gaitctl"
        assert page.evaluate(FITS), page.evaluate("document.documentElement.scrollWidth")
        page.screenshot(path=str(shots / "serve_overview.png"), full_page=True)

        page.click("#runs tr.group-head:has-text('bo_peers')")  # collapsed: the count stays
        page.wait_for_function(f"!{VISIBLE}.some(id => id.startsWith('bo_peers/'))")
        assert "2 runs" in page.inner_text("#runs tr.group-head:has-text('bo_peers')")
        page.click("#runs tr.group-head:has-text('bo_peers')")
        page.wait_for_function(f"{VISIBLE}.filter(id => id.startsWith('bo_peers/')).length === 2")

        page.fill("#filter", "branin")  # a recipe's name
        page.wait_for_function(f"{VISIBLE}.length === 2")
        assert all(i.startswith("bo_peers/") for i in page.evaluate(VISIBLE))
        assert page.evaluate("location.hash") == "#filter=branin"
        page.reload()  # the filter is in the URL: the same runs after a reload
        page.wait_for_selector("#runs tbody.group tr.run")
        assert page.input_value("#filter") == "branin" and len(page.evaluate(VISIBLE)) == 2
        page.fill("#filter", "failed")  # a status
        page.wait_for_function(f"{VISIBLE}.length === 1")
        assert page.evaluate(VISIBLE) == ["millirobot/c/seed-1"]
        page.fill("#filter", "Millirobot RUNNING")  # every word, in the path or the status
        page.wait_for_function(f"{VISIBLE}.length === 1")
        assert page.evaluate(VISIBLE) == ["millirobot/b/seed-1"]
        assert page.inner_text("#shown") == f"1 of {len(statuses)} runs"
        assert "1 of 3 runs" in page.inner_text("#runs tr.group-head:has-text('other runs')")
        page.fill("#filter", "bayesian")  # an optimiser
        page.wait_for_function(f"{VISIBLE}.length === 1")
        assert page.evaluate(VISIBLE) == ["bench/bayesian/seed-4"]
        assert page.evaluate(GROUPS) == [["session", ["bench/bayesian/seed-4"]]]  # groups without a match hidden
        page.click("#runs tr.run")
        page.wait_for_selector('#run-facts[data-trials="12"]')
        assert page.title() == "completed · bench/bayesian/seed-4 — gaitctl"
        assert page.get_attribute("nav a", "href") == "#filter=bayesian"  # back to the same runs
        browser.close()
    assert not errors, "\n".join(errors)


def test_a_run_of_48_parameters_shows_8_slice_plots_a_page_the_score_s_movers_first(night, served):
    need_chromium()
    from playwright.sync_api import sync_playwright

    server = served(night)
    ident = "wide/cpg/random/seed-1"
    rows = [r for r in json.loads(_get(server.url + f"api/run?id={ident}")[1])["trials_table"] if r["status"] == "completed"]
    names = [f"x{i:02d}" for i in range(48)]
    ranked = sorted(names, key=lambda n: -_eta_squared(rows, n))
    assert set(ranked[:3]) == {"x07", "x23", "x41"}  # the three the score depends on
    shown = "document.getElementById('slices').data.map(t => t.name)"
    errors = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        page.set_default_timeout(120_000)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(server.url + "#run=" + ident)
        page.wait_for_selector('#run-facts[data-trials="60"]')
        page.wait_for_function("(document.getElementById('slices').data || []).length > 0")
        assert page.evaluate(shown) == ranked[:8]
        assert page.inner_text("#dim-range") == "1–8 of 48 parameters" and page.is_disabled("#dim-prev")
        parallel = page.evaluate("document.getElementById('parallel').data[0].dimensions.map(d => d.label)")
        assert parallel == [*ranked[:8], "score"]
        assert page.evaluate(FITS), page.evaluate("document.documentElement.scrollWidth")
        page.click("#dim-next")
        page.wait_for_function(f"{shown}[0] === {json.dumps(ranked[8])}")
        assert page.evaluate(shown) == ranked[8:16] and page.inner_text("#dim-range") == "9–16 of 48 parameters"
        for _ in range(4):
            page.click("#dim-next")
        page.wait_for_function(f"{shown}[0] === {json.dumps(ranked[40])}")
        assert page.evaluate(shown) == ranked[40:] and page.is_disabled("#dim-next")
        page.goto(server.url + "#run=bench/bayesian/seed-4")  # two parameters: no pages
        page.wait_for_selector('#run-facts[data-trials="12"]')
        page.wait_for_function(f"{shown}.length === 2")
        assert page.is_hidden("#dim-pager")
        browser.close()
    assert not errors, "\n".join(errors)


def test_a_session_still_running_holds_the_runs_its_log_names(tmp_path, write, monkeypatch):
    from gaitctl.apps.serve.groups import groups
    from gaitctl.apps.serve.runs import RunIndex
    from gaitctl.apps.session.execute import run_session
    from gaitctl.apps.session.model import load_session

    monkeypatch.chdir(tmp_path)
    write("rig: bench\nkind: sim\nsimulated: true\n", "bench.yaml")
    for name in ("a", "b"):
        write(BASIC.replace("name: basic", f"name: {name}") + 'output: "results/runs/{name}/seed-{seed}"\n', f"{name}.yaml")
    session = write("name: night\nrig: bench.yaml\nresults: results/sessions\nqueue:\n  - recipe: a.yaml\n  - recipe: b.yaml\n",
                    "night.yaml")
    folder = run_session(load_session(session), quiet=True).folder
    (folder / "summary.json").unlink()  # written as the session ends: until then, its log names its runs
    run(load_recipe(write(BASIC, "loose.yaml")), Path("results") / "loose" / "seed-4")
    root = Path("results")
    found = groups(root, RunIndex(root).overview())
    assert [(g["kind"], g["label"], sorted(g["runs"])) for g in found] == [
        ("session", f"night ({folder.parent.name})", ["runs/a/seed-4", "runs/b/seed-4"])]
