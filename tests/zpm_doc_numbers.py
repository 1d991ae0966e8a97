"""Comparing a number printed in the docs with a fresh measurement (shared by the tests that
keep README.md and docs/ figures from going stale)."""

from __future__ import annotations


def within_last_digit(printed: str, value: float) -> bool:
    """``printed`` (e.g. "0.0022", "2.4e-04", "4500") is ``value`` to within one unit of
    its last significant digit (an integer's trailing zeros are not digits)."""
    mantissa, _, exp = printed.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    unit = 10.0 ** (-decimals + (int(exp) if exp else 0))
    if not exp and "." not in mantissa:
        unit = 10.0 ** (len(mantissa) - len(mantissa.rstrip("0")))
    return abs(float(printed) - value) <= unit
