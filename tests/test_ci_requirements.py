"""Where every test must run (.ci/run sets GAITCTL_REQUIRE_HIL), one that cannot fails, not skips."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent

PROBE = '''
import helpers

def test_needs_a_missing_extra():
    helpers.needs("gaitctl_no_such_module", "no-such-extra")
'''


@pytest.mark.parametrize("required, outcome", [(True, "1 failed"), (False, "1 skipped")])
def test_a_missing_extra_fails_only_where_every_test_must_run(tmp_path, required, outcome):
    (tmp_path / "test_probe.py").write_text(PROBE)
    env = {k: v for k, v in os.environ.items() if k != "GAITCTL_REQUIRE_HIL"}
    if required:
        env["GAITCTL_REQUIRE_HIL"] = "1"
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS), env.get("PYTHONPATH", "")])
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rs", str(tmp_path)],
                            cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert outcome in result.stdout, result.stdout
    assert "no-such-extra" in result.stdout
