"""The root of the project's error tree.

Every failure the project reports to a user derives from `GapbenchError`, through one class per
package: `sim.errors.SimError`, `firmware_cpl.errors.FirmwareCplError`,
`calibration.errors.CalibrationPackageError` and `bench.errors.BenchError`. The CLI catches
the root (and `OSError`) in one place and prints `str(error)`, which is one complete line
naming the file, field and value. Library messages name fields, never CLI flags.
"""

from __future__ import annotations


class GapbenchError(Exception):
    """A failure whose message is a complete one-line explanation for the user."""


class SimError(GapbenchError):
    """Failures of the simulator package: genotypes, configs, envelopes, run stores, executors."""
