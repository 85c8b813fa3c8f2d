"""Vocabulary the scenario builders share (one definition each)."""

from __future__ import annotations

import functools
import inspect
import math
import numbers
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

__all__ = ["variant", "check_choice", "check_number", "near", "matches", "reference_run", "row_near"]

REL_TOL = 1e-12  # a parameter equals a reference value to this tolerance (3e-4 vs 3 * 1e-4; absolute below 1)


def variant(build: Callable[..., Any], name: str, doc: str, **defaults: Any) -> Callable[..., Any]:
    """``build`` under ``name`` with other defaults: its signature says them and a direct call uses them.

    The scenario registry reads a builder's defaults from its signature (``build_defaults``), so the
    signature and the call must agree; a wrapper that only changed the signature would run a direct call
    with ``build``'s own defaults. A private parameter (a leading underscore) that ``defaults`` sets is
    fixed: it leaves the signature and a call cannot change it.

    Examples
    --------
    >>> def build(*, noise=0.0, Ts=1e-3):
    ...     return noise, Ts
    >>> noisy = variant(build, "build_noisy", "With noise.", noise=1e-3)
    >>> noisy(), noisy(Ts=1e-4), str(inspect.signature(noisy)), noisy.__name__
    ((0.001, 0.001), (0.001, 0.0001), '(*, noise=0.001, Ts=0.001)', 'build_noisy')
    """
    sig = inspect.signature(build)
    unknown = sorted(set(defaults) - set(sig.parameters))
    if unknown:
        raise TypeError(f"variant {name}: {unknown} are no parameters of {build.__name__}")

    fixed = {k: v for k, v in defaults.items() if k.startswith("_")}

    @functools.wraps(build)
    def wrapper(**kw: Any) -> Any:
        return build(**{**defaults, **kw, **fixed})

    wrapper.__signature__ = sig.replace(parameters=[q.replace(default=defaults.get(q.name, q.default))
                                                    for q in sig.parameters.values() if q.name not in fixed])
    wrapper.__doc__ = doc
    wrapper.__name__ = wrapper.__qualname__ = name
    return wrapper


def check_choice(name: str, what: str, value: Any, choices) -> Any:
    """``value`` if it is one of ``choices``, else a ValueError naming the builder ``name``, the parameter and the
    choices.

    Examples
    --------
    >>> check_choice("build_tras", "pairing", "rk4", ("seed", "physical"))
    Traceback (most recent call last):
    ...
    ValueError: build_tras: pairing='rk4' must be one of ['seed', 'physical']
    """
    if value not in choices:
        raise ValueError(f"{name}: {what}={value!r} must be one of {list(choices)}")
    return value


def check_number(name: str, what: str, value: Any, *, lo: float = -math.inf, strict: bool = False,
                 unit: str = "") -> float:
    """``value`` as a float if it is a finite number ``>= lo`` (``> lo`` when ``strict``), else a ValueError
    naming the builder ``name``, the parameter, its unit and the range.

    Examples
    --------
    >>> check_number("build_smib_fault", "clear_after", -0.1, lo=0.0, unit="s")
    Traceback (most recent call last):
    ...
    ValueError: build_smib_fault: clear_after=-0.1 [s] must be a finite number >= 0
    """
    ok = _is_number(value) and math.isfinite(value)
    if not ok or value < lo or (strict and value == lo):
        bound = f" {'>' if strict else '>='} {lo:g}" if math.isfinite(lo) else ""
        raise ValueError(f"{name}: {what}={value!r}{f' [{unit}]' if unit else ''} must be a finite number{bound}")
    return float(value)


def _is_number(v: Any) -> bool:
    """A real number (NumPy's scalars included), not a bool."""
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def near(value: float, ref: float) -> bool:
    """``value`` equals the reference number ``ref``, or differs by at most :data:`REL_TOL` times ``max(1, |ref|)``
    (relative above 1, absolute below).

    A reference band holds for the parameters it was measured with; a value computed on the way (a grid
    ``np.linspace(1e-4, 1e-2, 5)``, ``3 * 1e-4``) differs from the written one in the last digits.

    Examples
    --------
    >>> 3 * 1e-4 == 3e-4, near(3 * 1e-4, 3e-4), near(3.001e-4, 3e-4)
    (False, True, False)
    """
    return value == ref or abs(value - ref) <= REL_TOL * max(1.0, abs(ref))


def matches(params: Mapping[str, Any], **want: Any) -> bool:
    """Every ``want`` entry equals the run's parameter of that name: numbers by :func:`near`, anything else
    (names, ``None``, tuples) by ``==``; a parameter the run lacks matches ``None`` only.

    Examples
    --------
    >>> sp = {"controller": "hosm", "Ts": 3 * 1e-4, "efd_limits": None}
    >>> matches(sp, controller="hosm", Ts=3e-4, efd_limits=None), matches(sp, controller="hosm", Ts=1e-4)
    (True, False)
    """
    def same(have: Any, ref: Any) -> bool:
        return near(float(have), float(ref)) if _is_number(have) and _is_number(ref) else have == ref

    return all(same(params.get(k), v) for k, v in want.items())


def reference_run(res: Any, **want: Any) -> bool:
    """The result's scenario parameters :func:`match <matches>` the ones its reference values were measured
    with, and no block parameter was set by path over them (``--set g2.exc.ctrl.alpha=8`` leaves the build's
    ``alpha`` as it was, so the reference does not hold)."""
    return not res.scenario.overrides and matches(res.scenario.params, **want)


def row_near(table: Mapping[float, Any], value: float) -> Any:
    """The row of a reference table keyed by the number ``value`` :func:`near <near>` to it; ``None`` if none.

    Examples
    --------
    >>> bands = {500.0: (7.5, 10.0), 150.0: (4.0, 5.5)}
    >>> row_near(bands, 5 * 100.0), row_near(bands, 50.0)
    ((7.5, 10.0), None)
    """
    return next((row for key, row in table.items() if near(value, key)), None)
