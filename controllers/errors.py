"""Errors of the controllers package (kept free of the simulator so controllers stand alone)."""

from __future__ import annotations


class ParameterError(ValueError):
    """A controller parameter or input array is invalid; the message names it and the valid range."""
