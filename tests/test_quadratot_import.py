"""The real QuadraTot logs: import with their quirks, and the paper's Table 1 from them."""

import json
import shutil

import pytest
from conftest import ROOT
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.systems.quadratot.space import ROBOT_TABLE1 as TABLE_1  # the report's Table 1: the logs must give it

LOGS = ROOT / "tests" / "data" / "quadratot_logs"


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    out = tmp_path_factory.mktemp("quadratot")
    result = CliRunner().invoke(app, ["import", "quadratot", *map(str, sorted(LOGS.glob("log_*.txt"))),
                                      "--output", str(out / "runs")])
    assert result.exit_code == 0, result.stderr
    return out, result


def test_every_log_becomes_a_run_and_quirks_are_warned_with_file_and_lines(imported):
    out, result = imported
    assert result.stdout.count("imported ") == 20
    assert f"{LOGS}/log_linear_regression_c.txt: line 34: stray backslash after the fitness; accepted" in result.stderr
    assert f"{LOGS}/log_gradient_a.txt: lines 3-66: a sixth parameter value repeats the fitness" in result.stderr
    records = read_log(out / "runs" / "linear_regression" / "c" / LOG_NAME).records
    line_34 = next(r for r in records if r["type"] == "trial" and r["source_lines"] == [34])
    assert line_34["repeats"][0]["observations"]["fitness_px_per_10s"] == pytest.approx(12.0415945788)
    header = records[0]
    assert header["imported"]["starting_vector"] == "c" and len(header["imported"]["sha256"]) == 64
    data_lines = sum(1 for line in (LOGS / "log_linear_regression_c.txt").read_text().splitlines()
                     if line.strip() and not line.startswith("#"))
    assert sum(r["type"] == "trial" for r in records) == data_lines  # nothing dropped


def test_report_reproduces_table_1_to_two_decimals(imported):
    out, _ = imported
    result = CliRunner().invoke(app, ["report", str(out / "runs"), "--format", "json", "--out", str(out / "report")])
    assert result.exit_code == 0, result.stderr
    table = json.loads(result.stdout)["quadratot"]["table1"]
    for strategy, (a, b, c, average) in TABLE_1.items():
        row = table[strategy]
        assert [round(row[v], 2) for v in "abc"] == [a, b, c], strategy
        assert round(row["average"], 2) == average, strategy
    md = (out / "report" / "quadratot.md").read_text()
    assert "| Linear Regression | 27.58 | 12.51 | 1.95 | 14.01 |" in md
    assert "| Previous hand-coded gait (the report's number) | — | — | — | 5.16 |" in md
    assert {"quadratot_fig2_vector_a.png", "quadratot_fig5_average.png", "quadratot-explore-a-explore.png"} <= \
        {p.name for p in (out / "report").iterdir()}


def test_fig_5_standard_errors(imported):
    out, _ = imported
    data = json.loads(CliRunner().invoke(app, ["report", str(out / "runs"), "--format", "json"]).stdout)
    table = data["quadratot"]["table1"]
    assert table["linear_regression"]["standard_error"] == pytest.approx(7.44, abs=0.01)
    assert table["nelder_mead"]["standard_error"] == pytest.approx(1.94, abs=0.01)


def test_explore_logs_pair_duplicates_and_plot_each_dimension(imported):
    out, _ = imported
    records = read_log(out / "runs" / "explore" / "a" / LOG_NAME).records
    trials = [r for r in records if r["type"] == "trial"]
    assert len(trials) == 50 and all(len(t["repeats"]) == 2 for t in trials)
    data = json.loads(CliRunner().invoke(app, ["report", str(out / "runs" / "explore"), "--format", "json"]).stdout)
    dims = data["explore"][0]["dimensions"]
    assert set(dims) == {"amplitude", "wavelength", "scale", "front_back", "left_right"}
    assert all(sum(p["centre"] for p in points) == 1 for points in dims.values())


def test_a_bad_line_rejects_the_import_with_file_and_line_and_writes_nothing(tmp_path):
    broken = tmp_path / "log_random_a.txt"
    text = (LOGS / "log_random_a.txt").read_text().splitlines()
    text[5] = "216.7 7.08 1.96 0.02, not-a-number"
    text[9] = "1 2 3, 4"
    broken.write_text("\n".join(text) + "\n")
    result = CliRunner().invoke(app, ["import", "quadratot", str(broken), str(LOGS / "log_random_b.txt"),
                                      "--output", str(tmp_path / "runs")])
    assert result.exit_code == 2
    assert f"{broken}:6: fitness 'not-a-number' is not a number" in result.stderr
    assert f"{broken}:10: expected 5 SineModel5 parameters, found 3" in result.stderr
    assert not (tmp_path / "runs").exists()


def test_an_unknown_file_name_is_refused(tmp_path):
    odd = tmp_path / "log_annealing_a.txt"
    shutil.copy(LOGS / "log_random_a.txt", odd)
    result = CliRunner().invoke(app, ["import", "quadratot", str(odd), "--output", str(tmp_path / "runs")])
    assert result.exit_code == 2 and "strategy one of" in result.stderr


def test_simulated_runs_are_set_beside_the_robots_table_1_with_95_percent_intervals():
    from gaitctl.systems.quadratot import report as q

    report = q.QuadratotReport(vectors=["a", "b", "c"], physical=True, real=False)
    report.best = {"random": {"a": [1.0, 2.0, 3.0], "b": [4.0, 5.0, 6.0], "c": [7.0, 8.0, 9.0]},
                   "linear_regression": {"a": [10.0, 12.0], "b": [10.0, 11.0], "c": [9.0, 13.0]},
                   "svr": {"a": [0.5, 0.7], "b": [0.6, 0.8], "c": [0.4, 0.9]}}
    mean, low, high = report.cell_interval("random", "a")
    assert mean == 2.0 and low == pytest.approx(2.0 - 4.303 * 1 / 3 ** 0.5, abs=1e-3) and high > 3.0
    average, low, high = report.average_interval("random")
    assert average == 5.0 and 4.0 < low < 5.0 < high < 6.0  # resampled within each vector
    lines = q.beside_the_robot(report)
    cells = [line.strip("| ").split(" | ") for line in lines if line.startswith("| ") and "---" not in line]
    rows = {row[0]: row for row in cells}
    assert rows["Linear Regression"][5] == "1" and rows["Random search"][5] == "2"  # ranks here
    assert rows["Linear Regression"][8] == "1" and rows["Random search"][8] == "4"  # ranks on the robot
    assert rows["Random search"][6] == "6.04, 17.26, 4.90" and rows["SVM Regression"][6] == "—"
    assert "[" in rows["Random search"][1] and "[" in rows["Random search"][4]
    assert "Table 1 here beside the robot's" in q.markdown(report)
    report.real = True
    assert "beside the robot's" not in q.markdown(report)


def test_fig_2_to_5_keep_their_legends_inside_the_figure_and_draw_best_so_far_as_steps(imported):
    from gaitctl.runs.sources import read_run
    from gaitctl.systems.quadratot import report as q

    out, _ = imported
    report = q.extract([read_run(p.parent) for p in sorted((out / "runs").rglob(LOG_NAME))])
    assert report.real and report.vectors == ["a", "b", "c"]
    figures = [q.vector_figure(report, v) for v in report.vectors] + [q.average_figure(report)]
    for figure in figures:
        figure.draw_without_rendering()  # lays the figure out as savefig does
        (legend,) = figure.legends
        box, page = legend.get_window_extent(), figure.bbox
        assert page.x0 <= box.x0 and box.x1 <= page.x1 and page.y0 <= box.y0 and box.y1 <= page.y1, (box, page)
    for figure in figures[:3]:
        assert {line.get_drawstyle() for line in figure.axes[0].get_lines()} - {"default"} == {"steps-post"}
