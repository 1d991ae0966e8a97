"""What tests/cgen compares outputs against: the largest value of each unit."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np


def unit_scales(md: Any, values: Mapping[str, Any]) -> dict[str, float]:
    """Output name -> the largest ``|value|`` among the outputs of its unit (``md`` a
    model description): a difference of two terms that cancels to round-off (the DGCMG's
    ``u_B = h_dot + omega x h``) is compared with the size of its terms, not its own."""
    units = {v.name: v.unit for v in md.modelVariables}
    largest: dict[Any, float] = {}
    for k, x in values.items():
        largest[units[k]] = max(largest.get(units[k], 0.0), float(np.abs(x).max()))
    return {k: largest[units[k]] for k in values}
