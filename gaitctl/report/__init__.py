"""Reports: data extracted from run logs first (`extract`), thin renderers second (`render`)."""

from .extract import RunReport, extract

__all__ = ["RunReport", "extract"]
