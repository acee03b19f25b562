"""Errors of the calibration package."""

from __future__ import annotations


class RecordingError(ValueError):
    """A malformed recording or tracks file; the message names the file and the field."""


class PoorTimingError(RecordingError):
    """A recording whose frame or telemetry timing fails the quality gates (calibration.timing)."""


class CalibrationError(ValueError):
    """A fit that would write an impossible or unsupported value; the message names the aspect."""
