"""Overnight sessions: a queue of recipes on one rig inside a time window, run unattended."""
