"""Errors of the calibration package."""

from __future__ import annotations


class RecordingError(ValueError):
    """A malformed recording or tracks file; the message names the file and the field."""
