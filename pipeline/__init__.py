"""Tracking, prediction, planning and the mission engine: pure computation, no I/O and no UI."""
