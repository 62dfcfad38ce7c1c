"""Errors of the fitting subsystem."""
from __future__ import annotations


class FitError(ValueError):
    """A fit request that cannot be honoured: the message names the field, its value and what is
    allowed."""
