"""Exercises with feedback for the notebooks: :mod:`~vs_lib.teaching.exercises` registers them and checks answers."""

from __future__ import annotations

from vs_lib.teaching import exercises
from vs_lib.teaching.exercises import Feedback, check, get, report, summary

__all__ = ["exercises", "Feedback", "check", "get", "report", "summary"]
