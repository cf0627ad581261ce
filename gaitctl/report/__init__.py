"""Reports: data extracted from run logs first (`extract`), thin renderers second (`render`)."""

from .extract import RunReport, extract, find_runs

__all__ = ["RunReport", "extract", "find_runs"]
