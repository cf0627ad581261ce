"""The one reader of a run's log (runs.state.read_state) gives each of its callers what it
reads of a damaged log: a plan and a starting run (no run yet is an answer), a resume (damage
other than a torn tail is refused), and a report or a run a recipe reads (a run must be there)."""

import hashlib
import shutil
import textwrap

import pytest
from conftest import BASIC
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.errors import DamagedLog, InputError
from gaitctl.core.recipe import load_recipe
from gaitctl.report.run import FollowedRun, load_run
from gaitctl.runs.identity import run_status
from gaitctl.runs.log import LOG_NAME, decode_record, read_log
from gaitctl.runs.sources import read_run, unreadable_source
from gaitctl.runs.state import RunState, read_state

MODES = {"plan": {}, "resume": {"intact": True}, "report": {"required": True}}


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished run of 6 trials and its recipe; each test damages a copy."""
    folder = tmp_path_factory.mktemp("finished")
    recipe = folder / "recipe.yaml"
    recipe.write_text(textwrap.dedent(BASIC).lstrip().replace("trials: 12", "trials: 6"))
    assert invoke("run", recipe, "--output", folder / "run", "-q").exit_code == 0
    return recipe, folder / "run"


@pytest.fixture
def run(finished, tmp_path):
    recipe, run_dir = finished
    shutil.copytree(run_dir, tmp_path / "run")
    return load_recipe(recipe), tmp_path / "run"


def lines_of(run_dir):
    return (run_dir / LOG_NAME).read_bytes().splitlines(keepends=True)


def state_of(lines):
    return RunState.from_records([decode_record(line.rstrip(b"\n")) for line in lines])


def flip(run_dir, seq):
    """Flip one bit inside record `seq`, which valid records follow."""
    lines = lines_of(run_dir)
    lines[seq] = lines[seq][:12] + bytes([lines[seq][12] ^ 0x04]) + lines[seq][13:]
    (run_dir / LOG_NAME).write_bytes(b"".join(lines))


def test_a_torn_last_line_reads_as_the_log_without_it_for_every_caller(run):
    experiment, run_dir = run
    lines = lines_of(run_dir)
    torn = b"".join(lines)[:-20]  # the end record, never finished
    (run_dir / LOG_NAME).write_bytes(torn)
    expected = state_of(lines[:-1])
    assert expected.header is not None and expected.ended is None
    for mode, options in MODES.items():
        read = read_state(run_dir, **options)
        assert read.state == expected, mode
        assert read.contents.damage.torn and read.contents.sha256 == hashlib.sha256(torn).hexdigest(), mode
    assert run_status(run_dir, experiment) == "unfinished"
    source = read_run(run_dir)
    assert source.state == expected and source.log_sha256 == hashlib.sha256(torn).hexdigest()
    assert unreadable_source(str(run_dir)) is None
    loaded = load_run(run_dir)
    assert loaded.state == expected and loaded.log_sha256 == source.log_sha256
    assert loaded.summary.status == "unfinished" and loaded.summary.damaged.startswith("log.jsonl torn at record")
    assert FollowedRun(run_dir).update().state == expected
    assert (run_dir / LOG_NAME).read_bytes() == torn  # read, never cut


def test_a_repaired_log_reads_with_its_repair_and_the_trial_it_lost_for_every_caller(run):
    experiment, run_dir = run
    seq = next(r["seq"] for r in read_log(run_dir / LOG_NAME).records if r["type"] == "trial" and r["trial"] == 3)
    flip(run_dir, seq)
    assert invoke("repair", run_dir).exit_code == 0
    expected = state_of(lines_of(run_dir))
    assert [r["trial"] for r in expected.open_starts] == [3] and 3 not in expected.final
    assert expected.ended is None and len(expected.repairs) == 1  # the repair reopened the finished run
    for mode, options in MODES.items():
        read = read_state(run_dir, **options)
        assert read.state == expected and read.contents.damage is None, mode
    assert run_status(run_dir, experiment) == "unfinished"
    assert read_run(run_dir).state == expected
    loaded = load_run(run_dir)
    assert loaded.state == expected and "1 record lost" in loaded.summary.repaired
    assert loaded.summary.damaged is None
    assert FollowedRun(run_dir).update().state == expected


def test_damage_with_valid_records_after_it_is_refused_only_to_a_resume(run):
    experiment, run_dir = run
    seq = next(r["seq"] for r in read_log(run_dir / LOG_NAME).records if r["type"] == "trial" and r["trial"] == 3)
    expected = state_of(lines_of(run_dir)[:seq])
    flip(run_dir, seq)
    for mode in ("plan", "report"):
        read = read_state(run_dir, **MODES[mode])
        assert read.state == expected and not read.contents.damage.torn, mode
    with pytest.raises(DamagedLog, match=f"damaged at record {seq} "):
        read_state(run_dir, intact=True)
    assert run_status(run_dir, experiment) == "unfinished"
    assert read_run(run_dir).state == expected
    assert load_run(run_dir).summary.damaged.startswith(f"log.jsonl damaged at record {seq} ")


def test_a_damaged_header_is_no_run_to_a_plan_and_refused_to_every_other_caller(run):
    experiment, run_dir = run
    flip(run_dir, 0)
    assert read_state(run_dir).state == RunState()
    assert run_status(run_dir, experiment) == "new"
    for read in (lambda: read_state(run_dir, intact=True), lambda: read_state(run_dir, required=True),
                 lambda: read_run(run_dir), lambda: load_run(run_dir), lambda: FollowedRun(run_dir).update()):
        with pytest.raises(DamagedLog, match=r"damaged at record 0 \(byte 0, the header\)"):
            read()
    assert unreadable_source(str(run_dir)).startswith(f"{run_dir}/log.jsonl is damaged at record 0 (byte 0, the header)")


def test_a_directory_without_a_run_is_the_empty_state_or_refused(tmp_path):
    empty = tmp_path / "none"
    for options in ({}, {"intact": True}):
        assert read_state(empty, **options).state == RunState()
    assert not empty.exists()  # reading made nothing
    with pytest.raises(InputError, match=r"none: not a run directory \(no log\.jsonl\)"):
        read_state(empty, required=True)
    empty.mkdir()
    (empty / LOG_NAME).write_bytes(b'{"seq":0,"t":1.0,"type":"hea')  # the header, never finished
    assert read_state(empty).state == RunState()
    for read in (lambda: read_state(empty, required=True), lambda: read_run(empty), lambda: FollowedRun(empty).update()):
        with pytest.raises(InputError, match=r"log\.jsonl: the log has no valid header record"):
            read()
