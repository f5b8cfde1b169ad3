"""The one error of the discrete core: input that is not a problem it can take."""

from __future__ import annotations


class InvalidInstance(ValueError):
    """Malformed input to a solver or the refiner: node ids out of range, two agents on one
    start, starts and goals of different lengths, a plan to refine that is not valid. The
    adapters never pass such input; a caller that does gets this, with the reason."""
