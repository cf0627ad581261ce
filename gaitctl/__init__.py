"""gaitctl: an experiment runner for learning gait controllers on robots and their simulators."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("gaitctl")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+source"


def load_run(path):
    """The run in a run directory, for analysis: `.header`, `.recipe`, `.trials` (final trial
    records), `.confirm`, `.status` and `.trials_frame()` (a pandas DataFrame, one row per
    trial). Reads the log without locking it, so a run in progress can be loaded."""
    from gaitctl.report.run import load_run as load

    return load(path)
