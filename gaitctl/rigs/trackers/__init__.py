"""Trackers: how a trial's outcome is measured (simulator truth, camera, IR, mocap, a person)."""

from gaitctl.core.tracker import Tracker

__all__ = ["Tracker"]
