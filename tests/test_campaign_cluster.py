"""Campaigns on a batch queue (SLURM, PBS) through dask-jobqueue, against a fake queue: its
sbatch/qsub keep each job script and start it here in the background, so the Dask workers it
names really connect; scancel/qdel record the call and stop the job."""

import json
import os
import signal
import subprocess
import sys
from contextlib import suppress
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gaitctl.apps.cli import app

pytest.importorskip("dask_jobqueue")

ROOT = Path(__file__).resolve().parents[1]

SUBMIT = """#!/usr/bin/env bash
# {name} stand-in: keep the job script, start it here in its own process group, say the job id.
set -eu
queue="$(dirname "$0")"
id=$$
cp "${{@: -1}}" "$queue/job-$id.sh"
setsid bash "$queue/job-$id.sh" > "$queue/job-$id.log" 2>&1 < /dev/null &
echo $! > "$queue/job-$id.pid"
echo "{said}"
"""
CANCEL = """#!/usr/bin/env bash
# {name} stand-in: record the call, stop each job's process group.
queue="$(dirname "$0")"
echo "{name} $*" >> "$queue/cancelled.log"
for id in "$@"; do kill -TERM -- "-$(cat "$queue/job-$id.pid")" 2>/dev/null || true; done
"""
STATUS = "#!/usr/bin/env bash\n# {name} stand-in: no job is waiting\n"
COMMANDS = {"slurm": {"sbatch": (SUBMIT, "Submitted batch job $id"), "scancel": (CANCEL, ""), "squeue": (STATUS, "")},
            "pbs": {"qsub": (SUBMIT, "$id.fakepbs"), "qdel": (CANCEL, ""), "qstat": (STATUS, "")}}


@pytest.fixture
def fake_queue(tmp_path):
    """A folder of fake queue commands, put first on PATH; every job still running at the end is killed."""
    folder = tmp_path / "queue"
    folder.mkdir()
    for commands in COMMANDS.values():
        for name, (text, said) in commands.items():
            path = folder / name
            path.write_text(text.format(name=name, said=said))
            path.chmod(0o755)
    yield folder
    for pid_file in folder.glob("job-*.pid"):
        with suppress(ProcessLookupError, ValueError):
            os.killpg(int(pid_file.read_text()), signal.SIGKILL)


def _campaign(tmp_path, cluster: str) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(f"""name: tiny
problems:
  - recipe: {ROOT / "recipes" / "quickstart.yaml"}
    name: bump
    set: {{measure.repeats: 1, confirm.repeats: 0}}
optimisers: [{{kind: random}}]
seeds: [1, 2]
evaluations: 3
{cluster}""")
    return path


def _run(args: list[str], cwd: Path, queue: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PATH": f"{queue}{os.pathsep}{os.environ['PATH']}", "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "gaitctl", *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)


EXPECTED = {"slurm": ["#SBATCH -p short", "#SBATCH -t 01:00:00", "#SBATCH --mem=1G", "#SBATCH -A lab",
                      "#SBATCH --qos=quick"],
            "pbs": ["#PBS -q short", "#PBS -l walltime=01:00:00", "mem=1024MB", "#PBS -A lab", "#PBS --qos=quick"]}


@pytest.mark.parametrize("kind", ["slurm", "pbs"])
def test_a_campaign_runs_on_the_queue_and_cancels_its_jobs(tmp_path, fake_queue, kind):
    # the file asks for a queue the command line overrides, and a walltime it keeps
    other = "pbs" if kind == "slurm" else "slurm"
    campaign = _campaign(tmp_path, f"cluster: {{kind: {other}, queue: long, walltime: '01:00:00', account: lab, "
                                   "job_extra: [--qos=quick]}\n")
    result = _run(["campaign", "run", str(campaign), "--root", str(tmp_path / "root"), "--cluster", kind,
                   "--partition", "short", "--memory", "1GiB", "--jobs", "2", "--interface", "lo"], tmp_path, fake_queue)
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"submitting 2 {kind} jobs of 1 core to short" in result.stdout
    for seed in (1, 2):
        records = [json.loads(line) for line in (tmp_path / "root/bump/random" / f"seed-{seed}/log.jsonl")
                   .read_text().splitlines()]
        assert records[-1]["type"] == "end" and records[-1]["status"] == "completed"
        assert sum(r["type"] == "trial" and r["status"] == "completed" for r in records) == 3
    scripts = sorted(fake_queue.glob("job-*.sh"))
    assert len(scripts) == 2
    for script in scripts:
        text = script.read_text()
        assert all(line in text for line in EXPECTED[kind]), text
        assert "--nthreads 1" in text and "-p long" not in text and "-q long" not in text
    cancel = {"slurm": "scancel", "pbs": "qdel"}[kind]
    cancelled = (fake_queue / "cancelled.log").read_text().split()
    job_ids = {script.stem.removeprefix("job-") for script in scripts}
    assert set(cancelled) - {cancel} == job_ids and cancelled.count(cancel) >= 1


def test_a_dry_run_prints_the_job_script_and_submits_nothing(tmp_path, fake_queue):
    campaign = _campaign(tmp_path, "cluster:\n  kind: slurm\n  walltime: '00:30:00'\n  cores: 2\n"
                                   "  prologue: [module load python]\n")
    result = _run(["campaign", "run", str(campaign), "--root", str(tmp_path / "root"), "--dry-run",
                   "--walltime", "02:00:00"], tmp_path, fake_queue)
    assert result.returncode == 0, result.stderr
    for line in ("each slurm job runs:", "#SBATCH -t 02:00:00", "#SBATCH --cpus-per-task=2", "module load python",
                 "-m distributed.cli.dask_worker", "--nthreads 1 --memory-limit 1.00GiB --nworkers 2"):
        assert line in result.stdout
    assert "dry run: nothing written" in result.stdout
    assert not list(fake_queue.glob("job-*")) and not (tmp_path / "root").exists()


@pytest.mark.parametrize("cluster, args, error", [
    ("cluster: {kind: slurm, walltime: 2 hours}\n", [],
     "tiny.yaml:9:34: cluster.walltime: walltime is HH:MM:SS or D-HH:MM:SS"),
    ("cluster: {kind: slurm, memory: lots}\n", [], "tiny.yaml:9:32: cluster.memory: memory is a number and a unit"),
    ("cluster: {kind: lsf}\n", [], "tiny.yaml:9:17: cluster.kind: Input should be 'slurm' or 'pbs'"),
    ("", ["--cluster", "slurm", "--walltime", "90"], "--walltime 90: cluster.walltime: walltime is HH:MM:SS"),
    ("", ["--cluster", "pbs", "--cores", "0"], "--cores 0: cluster.cores: Input should be greater than or equal to 1"),
    ("", ["--walltime", "01:00:00"], "--walltime 01:00:00: cluster: missing required field 'kind'"),
    ("cluster: {kind: slurm}\n", ["--cluster", "local", "--jobs", "3"], "--jobs 3: a batch queue's options, but "
                                                                       "--cluster local"),
    ("cluster: {kind: slurm}\n", ["--workers", "2"], "--workers is for the local pool, but the campaign runs on slurm"),
    ("", ["--cluster", "slurm", "--interface", "nope"], "'nope' is not a valid network interface"),
])
def test_bad_queue_options_are_exit_2_at_the_field_or_the_option(tmp_path, cluster, args, error):
    campaign = _campaign(tmp_path, cluster)
    result = CliRunner().invoke(app, ["campaign", "run", str(campaign), "--root", str(tmp_path / "root"), *args])
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert error in result.stderr
    assert not (tmp_path / "root").exists()


def test_without_dask_jobqueue_the_queue_names_the_dask_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask_jobqueue", None)
    campaign = _campaign(tmp_path, "")
    result = CliRunner().invoke(app, ["campaign", "run", str(campaign), "--cluster", "slurm", "--dry-run"])
    assert result.exit_code == 2
    assert "--cluster slurm: cluster.kind: slurm needs dask-jobqueue: pip install 'gaitctl[dask]'" in result.stderr
    local = CliRunner().invoke(app, ["campaign", "run", str(campaign), "--cluster", "local", "--dry-run"])
    assert local.exit_code == 0, local.stderr
