"""Non-finite numbers in JSON-like values: strict JSON has no NaN or ±inf, which Python's
json writes as `NaN` / `Infinity` all the same. One walk, with the replacement its caller
needs (`null` for an undefined metric, a name in an error message, an encoding
PostgreSQL's json type accepts)."""

from __future__ import annotations

import math
from collections.abc import Callable
from numbers import Integral, Real
from typing import Any

__all__ = ["map_non_finite"]


def map_non_finite(value: Any, replace: Callable[[float], Any]) -> Any:
    """`value` with every NaN or ±inf number x (Python or numpy) replaced by `replace(x)`,
    recursively through dicts, lists and tuples (tuples become lists); numpy scalars become
    Python numbers, everything else is kept as it is."""
    if isinstance(value, bool | int | str) or value is None:
        return value
    if isinstance(value, Integral):
        return int(value)
    if isinstance(value, Real):
        x = float(value)
        return x if math.isfinite(x) else replace(x)
    if isinstance(value, dict):
        return {k: map_non_finite(v, replace) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [map_non_finite(v, replace) for v in value]
    return value
