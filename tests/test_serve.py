"""gaitctl serve end to end in headless chromium (Debian's, driven by Playwright), and its
access rules: loopback by default, a token anywhere else, a Host header naming the server, GET
only, nothing written."""

import http.client
import json
import os
import threading
import urllib.error
import urllib.request
from importlib.resources import files
from pathlib import Path

import helpers
import pytest
import test_biped_runs
from conftest import BASIC, ROOT
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.apps.serve.server import LiveView, allowed_hosts
from gaitctl.core.paramtext import format_value
from gaitctl.core.recipe import load_recipe
from gaitctl.runs.runner import run

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
BAYESIAN = BASIC.replace("x: {low: 0, high: 1, unit: mm}", "x: {low: 0, high: 1, step: 0.05, unit: mm}").replace(
    "optimiser: {kind: random}", "optimiser: {kind: bayesian, mode: paper, noise_variance: 0.001, signal_variance: 0.5}") \
    + "confirm: {repeats: 3}\n"
LIVE = BASIC.replace("helpers:bump", "helpers:gated_bump").replace("trials: 12", "trials: 8")


@pytest.fixture
def served(tmp_path):
    servers = []

    def start(root, **options):
        server = LiveView(root, port=0, **options)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        servers.append(server)
        return server
    yield start
    for server in servers:
        server.shutdown()
        server.server_close()


def _snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p): (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*") if p.is_file()}


def need_chromium() -> None:
    if not CHROMIUM.exists():
        helpers.unavailable("/usr/bin/chromium is missing (apt-get install chromium)")


def test_the_page_shows_every_run_and_a_trial_appended_meanwhile_within_5_s(tmp_path, write, served, monkeypatch):
    need_chromium()
    from playwright.sync_api import sync_playwright

    from gaitctl.apps.session import summary

    monkeypatch.chdir(tmp_path)  # served as `results`, the way a user starts it (the screenshot shows it)
    results = Path("results")
    bo_dir = results / "bench" / "bayesian" / "seed-4"
    finished = run(load_recipe(write(BAYESIAN, "bo.yaml")), bo_dir)
    summary.write(results / "sessions" / "2026-12-14" / "bench-overnight", {
        "name": "bench-overnight", "rig": "hardware_profiles/bench.yaml", "started": "2026-12-14T22:00:00",
        "ended": "2026-12-14T22:41:07", "window": "22:00-06:00", "exit_code": 0},
        [{"job": "bo.yaml (seed 4)", "outcome": "completed", "reason": finished.reason, "trials": 12, "budget": 12,
          "best": finished.best, "run_dir": str(bo_dir)}])
    run(load_recipe(test_biped_runs.write(tmp_path, trials=20, name="biped.yaml")), results / "biped" / "seed-5")
    live_dir = results / "bench" / "random" / "seed-4"
    live = threading.Thread(target=run, args=(load_recipe(write(LIVE, "live.yaml")), live_dir), daemon=True)
    live.start()
    for _ in range(3):
        helpers.GATE.release()
    server = served(results)
    shots = ROOT / os.environ.get("GAITCTL_SCREENSHOTS", tmp_path)  # a relative folder: from the repository's root
    errors = []
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.set_default_timeout(120_000)  # loading plotly on a loaded machine; the live update keeps 5 s
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.goto(server.url)
            page.wait_for_selector("#runs tr.run >> nth=1")
            rows = page.inner_text("#runs")
            assert "bayesian/seed-4" in rows and "random/seed-4" in rows and "completed" in rows
            assert "bench-overnight" in page.inner_text("#sessions")
            page.wait_for_selector("#runs tr.run:has-text('running') >> text=3/8")

            answers = []
            page.on("response", lambda r: answers.append(r) if "/api/run?id=bench%2Frandom" in r.url else None)
            page.click("#runs tr.run:has-text('random/seed-4')")
            page.wait_for_selector('#run-facts[data-trials="3"]')
            assert page.evaluate("document.getElementById('curve').data[0].x.length") == 3
            helpers.GATE.release()  # the run appends trial 3 now; the page must show it
            page.wait_for_selector('#run-facts[data-trials="4"]', timeout=5000)
            page.wait_for_function("document.getElementById('curve').data[0].x.length === 4", timeout=5000)
            assert page.locator("#trials tbody tr").count() == 4
            assert page.evaluate("document.getElementById('parallel').data[0].dimensions.length") == 3  # x, y, score
            for _ in range(4):  # the rest of the run: the page follows it by the changes alone
                helpers.GATE.release()
            live.join(timeout=60)
            full = json.loads(_get(server.url + "api/run?id=bench/random/seed-4")[1])
            page.wait_for_function("v => held && held.version === v", arg=full["version"], timeout=5000)
            assert page.evaluate("held") == full and page.locator("#trials tbody tr").count() == 8
            sent = [a.json() for a in answers]
            assert [a for a in sent if "trials_table" in a] == sent[:1]  # the whole run once, on opening it
            rows = len(sent[0]["trials_table"])
            for answer in sent[1:]:
                start, new_rows = answer.get("changes", {}).get("splice", {}).get("trials_table", (rows, []))
                assert start == rows  # only the trials the page did not have
                rows += len(new_rows)
            assert rows == 8

            page.goto(server.url + "#run=" + "bench/bayesian/seed-4")
            page.wait_for_selector('#run-facts[data-trials="12"]')
            page.wait_for_function("(document.getElementById('posterior').data || []).length === 8", timeout=60000)
            axes = page.evaluate("document.getElementById('slices').data.map(t => t.xaxis)")
            assert axes == ["x", "x2"]
            assert page.is_visible("#slices-panel") and page.is_visible("#parallel-panel")
            page.wait_for_timeout(300)  # let plotly finish its transitions before the picture
            page.screenshot(path=str(shots / "serve_run.png"), full_page=True)

            # an online learner's parameters are all structured: a moving mean, no empty panels
            page.goto(server.url + "#run=" + "biped/seed-5")
            page.wait_for_selector('#run-facts[data-trials="20"]')
            assert page.evaluate("document.getElementById('curve').data[1].name") == "mean of the last 100 trials"
            assert page.is_hidden("#slices-panel") and page.is_hidden("#parallel-panel")
            browser.close()
    finally:
        for _ in range(8):
            helpers.GATE.release()
        live.join(timeout=60)
    assert not errors, "\n".join(errors)


def _get(url: str, **headers) -> tuple[int, bytes]:
    request = urllib.request.Request(url, headers=headers)
    try:
        with urllib.request.urlopen(request, timeout=30) as answer:
            return answer.status, answer.read()
    except urllib.error.HTTPError as error:
        return error.code, error.read()


def _raw_get(server: LiveView, host: str) -> tuple[int, bytes]:
    """GET / with `host` as its Host header, as a page of another site pointed at 127.0.0.1 sends it."""
    connection = http.client.HTTPConnection(*server.server_address[:2], timeout=30)
    try:
        connection.putrequest("GET", "/", skip_host=True)
        connection.putheader("Host", host)
        connection.endheaders()
        answer = connection.getresponse()
        return answer.status, answer.read()
    finally:
        connection.close()


def test_a_request_naming_another_host_is_refused(tmp_path, basic_recipe, served):
    run(load_recipe(basic_recipe), tmp_path / "r" / "a")
    server = served(tmp_path / "r")
    port = server.server_address[1]
    for host in ("evil.example", f"evil.example:{port}", "127.0.0.1", f"localhost:{port + 1}", ""):
        status, body = _raw_get(server, host)
        assert status == 403 and b"Host" in body, host
    for host in (f"127.0.0.1:{port}", f"localhost:{port}", f"LocalHost:{port}", f"[::1]:{port}"):
        status, body = _raw_get(server, host)
        assert status == 200 and b"<html" in body.lower(), host
    assert _get(server.url + "api/runs")[0] == 200
    assert "mybox.lan:8050" in allowed_hosts("mybox.lan", 8050) and "localhost" in allowed_hosts("127.0.0.1", 80)
    assert allowed_hosts("0.0.0.0", 8050) is None  # the names it is reached by are unknown: the token guards it


def test_the_api_is_read_only_and_never_writes(tmp_path, basic_recipe, served):
    run(load_recipe(basic_recipe), tmp_path / "r" / "a")
    before = _snapshot(tmp_path / "r")
    server = served(tmp_path / "r")
    status, body = _get(server.url + "api/runs")
    (summary,) = json.loads(body)["runs"]
    assert status == 200 and summary["id"] == "a" and summary["trials"] == 12 and summary["status"] == "completed"
    status, body = _get(server.url + "api/run?id=a")
    detail = json.loads(body)
    assert len(detail["trials_table"]) == 12 and detail["curve"]["best_so_far"][-1] == summary["best"]["score"]
    assert _get(server.url + "api/run?id=a&version=" + detail["version"])[1] == \
        json.dumps({"unchanged": True, "version": detail["version"]}).encode()
    assert _get(server.url + "api/run?id=../../etc")[0] == 404
    assert _get(server.url + "static/../../runner.py")[0] == 404
    request = urllib.request.Request(server.url + "api/runs", data=b"{}", method="POST")
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(request, timeout=30)
    assert refused.value.code == 405
    assert _snapshot(tmp_path / "r") == before


def test_a_log_being_appended_is_read_up_to_its_last_whole_record(tmp_path, basic_recipe, served):
    run(load_recipe(basic_recipe), tmp_path / "r" / "a")
    with open(tmp_path / "r" / "a" / "log.jsonl", "ab") as fh:
        fh.write(b'{"seq":40,"t":1.0,"type":"tri')  # a record half written
    server = served(tmp_path / "r")
    (summary,) = json.loads(_get(server.url + "api/runs")[1])["runs"]
    assert summary["trials"] == 12 and summary["damaged"]


def test_beyond_loopback_a_token_from_an_owner_only_file_is_required(tmp_path, basic_recipe, served):
    run(load_recipe(basic_recipe), tmp_path / "r" / "a")
    with pytest.raises(Exception, match="--token-file"):
        LiveView(tmp_path / "r", host="0.0.0.0", port=0)
    secret = "s3cret-token-of-enough-length"
    server = served(tmp_path / "r", token=secret)
    assert _get(server.url + "api/runs")[0] == 401
    assert _get(server.url + "api/runs?token=wrong-token-wrong-token")[0] == 401
    assert _get(server.url + "api/runs?token=" + secret)[0] == 200
    assert _get(server.url + "api/runs", Authorization=f"Bearer {secret}")[0] == 200
    token_file = tmp_path / "token"
    for mode, text, said in ((0o644, secret, "must be readable only by its owner"), (0o600, "short", "is shorter than 16"),
                             (None, "", "cannot read")):
        if mode is None:
            token_file.unlink()
        else:
            token_file.write_text(text)
            token_file.chmod(mode)
        result = CliRunner().invoke(app, ["serve", str(tmp_path / "r"), "--host", "0.0.0.0", "--token-file", str(token_file)])
        # named as the file it is, not as a tracker's token
        assert result.exit_code == 2 and said in result.stderr and "serve token file (--token-file)" in result.stderr
        assert "tracker" not in result.stderr
    result = CliRunner().invoke(app, ["serve", str(tmp_path / "r"), "--host", "0.0.0.0"])
    assert result.exit_code == 2 and "--token-file" in result.stderr


# What Python's `g` makes of them differs from toPrecision's: trailing zeros of a whole number,
# exponent forms, ties (12345, 1.0625: Python rounds them to even), a carry into a new digit.
TRICKY = [1000, 1500, -2650, 0.0001, 12000, 1e-9, 3.14159, 0, -0.5, 123456, 2.5e-5, 12345, 1.0625, 9999.5,
          0.00009999, -0.0, 0.125, 1e21, 0.1 + 0.2]


def test_the_page_writes_numbers_as_the_cli_does():
    need_chromium()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        page = browser.new_page()
        page.add_script_tag(content=(files("gaitctl.apps.serve") / "static" / "app.js").read_text())
        shown = page.evaluate("xs => xs.map((x) => [fmt(x), fmt(x, 2), paramText(x)])", TRICKY)
        browser.close()
    # a score (`:.4g`), a confirmation's std (`:.2g`), a parameter as the log holds it (an int whole)
    expected = [[format_value(float(x)), format(float(x), ".2g"), format_value(x)] for x in TRICKY]
    assert dict(zip(map(repr, TRICKY), shown)) == dict(zip(map(repr, TRICKY), expected))


FITTED = BASIC.replace("helpers:bump", "gaitctl.systems.functions.objectives:gaussian_bump").replace(
    "    y: {low: 0, high: 1, step: 0.1}\n", "    y: {low: 0, high: 1, step: 0.1}\n    gait: [trot, pace]\n").replace(
    "optimiser: {kind: random}", "optimiser: {kind: bayesian}").replace("trials: 12", "trials: 7")


def _served_posterior(served, results: Path, ident: str) -> dict:
    status, body = _get(served(results).url + f"api/posterior?id={ident}")
    assert status == 200, body
    return json.loads(body)["posterior"]


def _replayed(recipe: Path, run_dir: Path):
    """The run's optimiser built from its recipe and told its logged trials, as a resume does."""
    import gaitctl
    from gaitctl.runs.state import finished_trial

    experiment = load_recipe(recipe)
    optimiser = experiment.build("optimiser", space=experiment.space, seed=experiment.recipe.seed)
    for record in gaitctl.load_run(run_dir).state.final.values():
        optimiser.tell(finished_trial(record, run_dir))
    return experiment.space, optimiser


def test_the_posterior_of_a_fitted_bayesian_run_is_its_models_prediction_through_the_best_point(
        tmp_path, write, served):
    import numpy as np

    recipe = write(FITTED)
    run_dir = tmp_path / "results" / "bo" / "seed-4"
    best = run(load_recipe(recipe), run_dir).best
    shown = _served_posterior(served, tmp_path / "results", "bo/seed-4")
    assert shown["through"] == best["params"] and set(shown["dimensions"]) == {"x", "y"}  # gait is a choice

    space, optimiser = _replayed(recipe, run_dir)
    fitted = optimiser.fitted
    assert fitted is not None and len(fitted._y) == 7  # the default mode: fitted, told every trial
    posterior = fitted.posterior(np.random.default_rng(0))
    for name, values in shown["dimensions"].items():
        xs = np.array(values["x"])
        expected_x = space.dimensions[name].values() if name == "y" else np.linspace(0, 1, len(xs))
        assert xs == pytest.approx(np.asarray(expected_x, dtype=float))  # every y level; x across its range
        points = np.array([fitted.encoding.encode({**best["params"], name: float(x)}) for x in xs])
        mean, variance = posterior.gp.predict(points)  # standardised: back to the run's own score units
        assert values["mean"] == pytest.approx(posterior.constant + posterior.centre + posterior.scale * mean, rel=1e-9)
        assert values["std"] == pytest.approx(posterior.scale * np.sqrt(variance), rel=1e-9)
        assert all(s > 0 for s in values["std"])
    y = shown["dimensions"]["y"]  # through the best point: the model there, near what was measured there
    at_best = y["x"].index(pytest.approx(best["params"]["y"]))
    assert abs(y["mean"][at_best] - best["score"]) < 3 * y["std"][at_best] + 0.05


def test_the_posterior_of_a_paper_mode_run_is_its_grid_gp_through_the_best_point(tmp_path, write, served):
    import numpy as np

    recipe = write(BAYESIAN)
    run_dir = tmp_path / "results" / "paper" / "seed-4"
    best = run(load_recipe(recipe), run_dir).best
    shown = _served_posterior(served, tmp_path / "results", "paper/seed-4")
    assert shown["through"] == pytest.approx(best["params"]) and set(shown["dimensions"]) == {"x", "y"}

    space, optimiser = _replayed(recipe, run_dir)
    gp = optimiser.model()
    for name, values in shown["dimensions"].items():
        assert values["x"] == pytest.approx([float(v) for v in space.dimensions[name].values()])
        rows = [space.row({**best["params"], name: x}) for x in values["x"]]
        assert values["mean"] == pytest.approx(gp.mean[rows], rel=1e-9)
        assert values["std"] == pytest.approx(np.sqrt(gp.variance[rows]), rel=1e-9)


def test_a_browser_that_hangs_up_is_no_error_but_anything_else_is_printed(tmp_path, served, capsys):
    server = served(tmp_path)
    for lost, printed in ((ConnectionResetError(104, "Connection reset by peer"), False),
                          (BrokenPipeError(32, "Broken pipe"), False), (TimeoutError("timed out"), False),
                          (ValueError("a bug"), True)):
        try:
            raise lost
        except Exception:  # noqa: BLE001 - handle_error reads the exception being handled
            server.handle_error(None, ("127.0.0.1", 40000))
        assert ("Traceback" in capsys.readouterr().err) is printed
