"""gaitctl: an experiment runner for learning gait controllers on robots and their simulators."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("gaitctl")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+source"
