"""Errors of the evaluation subsystem."""
from __future__ import annotations


class EvaluationError(ValueError):
    """An input the evaluation cannot use; the message names the field, its value and what is
    allowed."""
