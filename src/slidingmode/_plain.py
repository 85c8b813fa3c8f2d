"""NumPy values as plain Python, by one rule, for JSON, reports and recorded parameters."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["plain", "json_default"]


def plain(v: Any, *, tuples: bool = True) -> Any:
    """``v`` with arrays as (nested) lists, NumPy scalars as Python numbers, tuples as lists, recursively
    (``tuples=False``: a tuple is kept as it is, as a recorded parameter value keeps the type it was given).

    >>> plain({"a": np.arange(2), "b": (np.float64(0.5), 1), "c": "x"})
    {'a': [0, 1], 'b': [0.5, 1], 'c': 'x'}
    >>> plain((1, 2), tuples=False)
    (1, 2)
    """
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, tuple) and not tuples:
        return v
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if isinstance(v, Mapping):
        return {k: plain(x) for k, x in v.items()}
    return v


def json_default(obj: Any) -> Any:
    """``json.dumps(..., default=json_default)``: NumPy values and tuples by :func:`plain`; anything else refused.

    >>> import json
    >>> json.dumps({"x": np.float32(0.25)}, default=json_default)
    '{"x": 0.25}'
    """
    out = plain(obj)
    if out is obj:
        raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
    return out
