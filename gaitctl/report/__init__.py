"""Layer 4, the generic report: data extracted from run logs first (`extract`), thin renderers second
(`render`), comparisons over seeds. It imports the core and runs, never a system: each
system's paper report is registered (entry point group `gaitctl.reports`) and found by the CLI."""

from .extract import RunReport, extract, find_runs

__all__ = ["RunReport", "extract", "find_runs"]
