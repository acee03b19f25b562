"""Errors of the calibration package."""

from __future__ import annotations

from sim.errors import GapbenchError


class CalibrationPackageError(GapbenchError):
    """Failures of the calibration package: recordings, tracks, fits."""


class RecordingError(CalibrationPackageError, ValueError):
    """A malformed recording or tracks file; the message names the file and the field."""


class PoorTimingError(RecordingError):
    """A recording whose frame or telemetry timing fails the quality gates (calibration.timing)."""


class CalibrationError(CalibrationPackageError, ValueError):
    """A fit that would write an impossible or unsupported value; the message names the aspect."""
