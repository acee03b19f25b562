"""Errors raised for bad genotype documents."""

from __future__ import annotations

from sim.errors import SimError


class GenotypeError(SimError, ValueError):
    """A genotype document is malformed or out of range.

    `problems` holds one line per problem found, each naming the file, element path,
    attribute and bad value; `str(error)` is the first of them.
    """

    def __init__(self, problems: list[str]):
        self.problems = list(problems) or ["invalid genotype"]
        super().__init__(self.problems[0])


def describe(source: str, path: str, attribute: str | None, value: object, reason: str) -> str:
    """One line naming where the problem is and what was wrong."""
    where = f"{source}: {path}"
    if attribute is not None:
        shown = "(missing)" if value is None else repr(str(value))
        return f"{where}: attribute {attribute}={shown}: {reason}"
    return f"{where}: {reason}"
