"""Vocabulary the scenario builders share (one definition each)."""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from typing import Any

__all__ = ["variant"]


def variant(build: Callable[..., Any], name: str, doc: str, **defaults: Any) -> Callable[..., Any]:
    """``build`` under ``name`` with other defaults: its signature says them and a direct call uses them.

    The scenario registry reads a builder's defaults from its signature (``build_defaults``), so the
    signature and the call must agree; a wrapper that only changed the signature would run a direct call
    with ``build``'s own defaults.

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

    @functools.wraps(build)
    def wrapper(**kw: Any) -> Any:
        return build(**{**defaults, **kw})

    wrapper.__signature__ = sig.replace(parameters=[q.replace(default=defaults.get(q.name, q.default))
                                                    for q in sig.parameters.values()])
    wrapper.__doc__ = doc
    wrapper.__name__ = wrapper.__qualname__ = name
    return wrapper
