"""Frozen, documented, validated parameter dataclasses.

Every block carries one parameter dataclass built with :func:`paramclass` and
:func:`param`. Each field has a unit, a one-line doc and optional bounds; the
bounds are checked on construction and the error names the class, the field,
its value, its unit and the allowed range.

Scalars are stored as ``float``; array fields (``ndim >= 1``) as read-only
float64 arrays. Structural integers (a differentiator's order, the number of
machines) are not parameters: they are constructor arguments of the block,
because they change the state layout.

Examples
--------
>>> from slidingmode.params import paramclass, param
>>> @paramclass
... class MassParams:
...     m: float = param(1.0, unit="kg", doc="mass", gt=0)
>>> MassParams(m=2.0).m
2.0
>>> MassParams(m=-1.0)
Traceback (most recent call last):
...
ValueError: MassParams.m=-1.0 [kg] must be > 0
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["param", "param_like", "paramclass", "fields_of", "field_info", "dims_of", "check_value", "check_shapes",
           "check_order", "check_interval", "pack_params", "positive", "is_boolean", "unit_text"]

_BOUND_OPS = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}


def param(
    default: Any,
    *,
    unit: str,
    doc: str,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    ndim: int | None = None,
    shape: tuple[int | str, ...] | None = None,
    finite: bool = True,
) -> Any:
    """Declare a parameter field with unit, doc and bounds.

    Parameters
    ----------
    default : float or array_like
        Default value. Array defaults are copied for every instance.
    unit : str
        Physical unit, shown in errors and docs ("s", "pu", "rad/s", "-").
    doc : str
        One-line description.
    gt, ge, lt, le : float, optional
        Strict (``gt``, ``lt``) and inclusive (``ge``, ``le``) bounds, checked
        element-wise.
    ndim : int
        0 for a scalar, 1 for a vector, 2 for a matrix (default: ``len(shape)``, else 0).
    shape : tuple of int or str, optional
        Declared shape of an array field. An ``int`` is a fixed length; a name
        (``"n"``) is a dimension shared with the other fields that use it, so
        ``G: shape=("n", "n")`` and ``H: shape=("n",)`` must agree on ``n``
        (checked on construction, the error names both fields).
    finite : bool
        Reject NaN and infinities (default True).

    Examples
    --------
    >>> @paramclass
    ... class NetParams:
    ...     H: np.ndarray = param([3.0, 6.0], unit="s", doc="inertia per machine", shape=("n",), gt=0)
    ...     G: np.ndarray = param(np.eye(2), unit="pu", doc="reduced conductance", shape=("n", "n"))
    >>> NetParams(G=np.eye(3))
    Traceback (most recent call last):
    ...
    ValueError: NetParams.G: shape (3, 3) does not match ('n', 'n'): n = 2 from H (shape (2,))
    """
    if shape is not None:
        shape = tuple(shape)
        if not all(isinstance(d, str) and d.isidentifier() or (isinstance(d, int) and d >= 0) for d in shape):
            raise ValueError(f"param: shape={shape!r} must hold lengths >= 0 or dimension names")
        if ndim is not None and ndim != len(shape):
            raise ValueError(f"param: ndim={ndim} disagrees with shape={shape!r}")
    ndim = len(shape) if shape is not None else (ndim or 0)
    meta = {"unit": unit, "doc": doc, "ndim": ndim, "shape": shape, "finite": finite,
            "bounds": {k: v for k, v in (("gt", gt), ("ge", ge), ("lt", lt), ("le", le))
                       if v is not None}}
    if ndim == 0:
        return dataclasses.field(default=float(default), metadata=meta)
    arr = np.array(default, dtype=float)
    return dataclasses.field(default_factory=lambda: arr.copy(), metadata=meta)


def param_like(params_cls: type, name: str, **changes: Any) -> Any:
    """The field ``name`` of ``params_cls`` declared again in another parameter class: its default, unit, doc,
    bounds and shape, with ``changes`` (any argument of :func:`param`). Where two models share a physical
    parameter, its facts are written once.

    Examples
    --------
    >>> @paramclass
    ... class Bus:
    ...     V: float = param(1.0, unit="pu", doc="bus voltage", ge=0)
    >>> @paramclass
    ... class Machine:
    ...     H: float = param(3.5, unit="s", doc="inertia", gt=0)
    ...     V: float = param_like(Bus, "V", doc="terminal bus voltage V_t")
    >>> Machine().V, field_info(Machine)[1]["unit"], field_info(Machine)[1]["doc"]
    (1.0, 'pu', 'terminal bus voltage V_t')
    >>> Machine(V=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: Machine.V=-1.0 [pu] must be >= 0
    """
    try:
        f = next(f for f in fields_of(params_cls) if f.name == name)
    except StopIteration:
        raise KeyError(f"param_like: {params_cls.__name__} has no field {name!r}") from None
    m = f.metadata
    kw = {"default": f.default if f.default is not dataclasses.MISSING else f.default_factory(), "unit": m["unit"],
          "doc": m["doc"], "shape": m["shape"], "finite": m["finite"], **m["bounds"]}
    if m["shape"] is None:
        kw["ndim"] = m["ndim"]
    kw.update(changes)
    return param(kw.pop("default"), **kw)


def positive(name: str, value: Any, unit: str = "", *, owner: str = "") -> float:
    """``float(value)`` if it is a finite number > 0, else an error naming ``owner: name`` and ``unit``.

    For arguments of public functions (``differentiate``, gain helpers,
    offline observers) that are not dataclass fields.

    >>> positive("dt", 1e-3, "s", owner="differentiate")
    0.001
    >>> positive("dt", -1.0, "s", owner="differentiate")
    Traceback (most recent call last):
    ...
    ValueError: differentiate: dt=-1.0 [s] must be > 0 and finite
    """
    label = f"{owner}: {name}" if owner else name
    unit_text = f" [{unit}]" if unit else ""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{label} must be a number{unit_text}, got {value!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{label}={value!r}{unit_text} must be > 0 and finite")
    return v


def check_order(owner: str, obj: Any, chain: Sequence[str], unit: str, *, strict: Sequence[bool] | None = None,
                rule: str = "") -> None:
    """``obj.<chain[0]> < obj.<chain[1]> < ...`` (``<=`` where ``strict`` says False), element by element for
    array fields, or the error naming the first pair and element that break it (and ``rule``, the whole order).

    >>> from types import SimpleNamespace
    >>> check_order("P", SimpleNamespace(a=np.array([1.0, 3.0]), b=np.array([2.0, 2.0])), ("a", "b"), "pu")
    Traceback (most recent call last):
    ...
    ValueError: P.a[1]=3.0 [pu] must be < b[1]=2.0 [pu]
    """
    strict = [True] * (len(chain) - 1) if strict is None else list(strict)
    for (lo, hi), st in zip(zip(chain, chain[1:]), strict):
        a, b = np.asarray(getattr(obj, lo), dtype=float), np.asarray(getattr(obj, hi), dtype=float)
        bad = np.flatnonzero(np.atleast_1d(a >= b if st else a > b))
        if bad.size:
            at = "" if a.ndim == 0 else f"[{int(bad[0])}]"
            x, y = (float(a), float(b)) if a.ndim == 0 else (float(a[bad[0]]), float(b[bad[0]]))
            raise ValueError(f"{owner}.{lo}{at}={x!r} [{unit}] must be {'<' if st else '<='} {hi}{at}={y!r} [{unit}]"
                             + (f" ({rule})" if rule else ""))


def check_interval(what: str, value: Any, *, finite: bool = True, strict: bool = False) -> tuple[float, float]:
    """``value`` as a pair ``(lo, hi)`` of floats with ``lo <= hi`` (``lo < hi`` if ``strict``; infinite ends
    allowed unless ``finite``), or the error naming ``what`` and the rule: one rule for every range a user gives
    (simulation bounds, plotted bands, design boxes).

    >>> check_interval("bounds['x']", (2, 1), finite=False, strict=True)
    Traceback (most recent call last):
    ...
    ValueError: bounds['x']=(2.0, 1.0) needs lo < hi (use +-inf for one side)
    """
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{what}={value!r} must be a pair (lo, hi) of numbers") from None
    ok = (lo < hi if strict else lo <= hi) and not (finite and not (math.isfinite(lo) and math.isfinite(hi)))
    if not ok:  # NaN fails every comparison
        rule = f"{'finite ' if finite else ''}lo {'<' if strict else '<='} hi" + ("" if finite else
                                                                                 " (use +-inf for one side)")
        raise ValueError(f"{what}=({lo!r}, {hi!r}) needs {rule}")
    return lo, hi


def unit_text(meta: dict) -> str:
    """The unit of a field's metadata in brackets (placeholders such as ``[u]`` are not bracketed twice).

    >>> unit_text({"unit": "rad/s"}), unit_text({"unit": "[u]"})
    ('[rad/s]', '[u]')
    """
    u = meta["unit"]
    return u if u.startswith("[") and u.endswith("]") else f"[{u}]"


def _range_text(bounds: dict[str, float]) -> str:
    return " and ".join(f"{_BOUND_OPS[k]} {v:g}" for k, v in bounds.items()) or "finite"


def check_value(owner: str, name: str, meta: dict, value: Any, *, batched: bool = False) -> Any:
    """Convert and check one field value; raise ``ValueError``/``TypeError`` naming it.

    With ``batched=True`` the value may carry one extra leading (batch) axis.
    Returns a float (scalar field, unbatched) or a read-only float64 array.
    """
    label = f"{owner}.{name}"
    if is_boolean(value):
        raise TypeError(f"{label}: expected a number or array of numbers {unit_text(meta)}, got {value!r} (a boolean, "
                        "which would silently count as 1 or 0)")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{label}: expected a number or array of numbers {unit_text(meta)}, "
                        f"got {value!r}") from None
    want = meta["ndim"] + (1 if batched else 0)
    if arr.ndim != want:
        kind = "a scalar" if meta["ndim"] == 0 else f"an array with ndim={meta['ndim']}"
        extra = " plus one leading batch axis" if batched else ""
        raise ValueError(f"{label}: expected {kind}{extra} {unit_text(meta)}, got shape {arr.shape}")
    if meta["finite"] and not np.all(np.isfinite(arr)):
        raise ValueError(f"{label}={_show(value)} {unit_text(meta)} must be finite")
    for op, bound in meta["bounds"].items():
        ok = {"gt": arr > bound, "ge": arr >= bound, "lt": arr < bound, "le": arr <= bound}[op]
        if not np.all(ok):
            bad = arr[~ok].flat[0] if arr.ndim else float(arr)
            raise ValueError(f"{label}={_show(bad)} {unit_text(meta)} must be "
                             f"{_range_text(meta['bounds'])}")
    if arr.ndim == 0:
        return float(arr)
    arr.setflags(write=False)
    return arr


def is_boolean(value: Any) -> bool:
    """Whether ``value`` is a boolean or holds one (NumPy would take it as the number 1 or 0).

    >>> is_boolean(True), is_boolean([1.0, np.True_]), is_boolean(np.array([0, 1])), is_boolean(1.0)
    (True, True, False, False)
    """
    if isinstance(value, (bool, np.bool_)):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype == bool
    if isinstance(value, (list, tuple)):
        return any(is_boolean(v) for v in value)
    return False


def _show(value: Any) -> str:
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = float(value)
    if isinstance(value, (float, int, np.floating)) and math.isfinite(float(value)):
        return repr(float(value))
    return repr(value) if np.ndim(value) == 0 else np.array2string(np.asarray(value), threshold=6)


def paramclass(cls: type) -> type:
    """Make ``cls`` a frozen, slotted dataclass whose fields are validated.

    A class may define ``_check(self)`` for cross-field conditions (called
    after the per-field checks); it should raise ``ValueError`` naming the
    fields involved.
    """
    user_post = cls.__dict__.get("_check")

    def __post_init__(self: Any) -> None:
        for f in dataclasses.fields(self):
            value = check_value(type(self).__name__, f.name, f.metadata, getattr(self, f.name))
            object.__setattr__(self, f.name, value)
        check_shapes(self)
        if user_post is not None:
            user_post(self)

    def __eq__(self: Any, other: Any) -> bool:
        if type(self) is not type(other):
            return NotImplemented
        return all(np.array_equal(getattr(self, f.name), getattr(other, f.name))
                   for f in dataclasses.fields(self))

    def __repr__(self: Any) -> str:
        inner = ", ".join(f"{f.name}={_show(getattr(self, f.name))}" for f in dataclasses.fields(self))
        return f"{type(self).__name__}({inner})"

    cls.__post_init__ = __post_init__  # set before dataclass() so its __init__ calls it
    cls = dataclasses.dataclass(frozen=True, eq=False)(cls)
    cls.__eq__ = __eq__
    cls.__hash__ = None
    cls.__repr__ = __repr__
    return cls


def check_shapes(obj: Any) -> None:
    """Check declared shapes; a named dimension takes its length from the first field that uses it."""
    dims: dict[str, tuple[int, str, tuple[int, ...]]] = {}
    cls = type(obj).__name__
    for f in dataclasses.fields(obj):
        decl = f.metadata.get("shape")
        if decl is None:
            continue
        actual = np.shape(getattr(obj, f.name))
        for d, n in zip(decl, actual):
            if isinstance(d, int) and d != n:
                raise ValueError(f"{cls}.{f.name}: shape {actual} does not match {decl}")
            if isinstance(d, str):
                if d in dims and dims[d][0] != n:
                    first, src_shape = dims[d][1], dims[d][2]
                    raise ValueError(f"{cls}.{f.name}: shape {actual} does not match {decl}: "
                                     f"{d} = {dims[d][0]} from {first} (shape {src_shape})")
                dims.setdefault(d, (n, f.name, actual))


def dims_of(params: Any) -> dict[str, int]:
    """Lengths of the named dimensions of ``params`` (e.g. ``{"n": 3}`` machines).

    >>> @paramclass
    ... class P:
    ...     H: np.ndarray = param([3.0, 6.0, 1.0], unit="s", doc="inertia", shape=("n",))
    >>> dims_of(P())
    {'n': 3}
    """
    out: dict[str, int] = {}
    for f in dataclasses.fields(params):
        for d, n in zip(f.metadata.get("shape") or (), np.shape(getattr(params, f.name))):
            if isinstance(d, str):
                out.setdefault(d, n)
    return out


def fields_of(params_cls: type) -> tuple[dataclasses.Field, ...]:
    """The declared fields of a parameter class, in packing order."""
    return dataclasses.fields(params_cls)


def field_info(params_cls: type) -> list[dict[str, Any]]:
    """Rows ``{name, unit, doc, range, default}`` for documentation tables."""
    rows = []
    for f in fields_of(params_cls):
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        rows.append({"name": f.name, "unit": f.metadata["unit"], "doc": f.metadata["doc"],
                     "range": _range_text(f.metadata["bounds"]), "default": default,
                     "shape": f.metadata.get("shape")})
    return rows


def pack_params(params: Any) -> np.ndarray:
    """Concatenate every field of ``params`` (declaration order, C order) into one float64 vector."""
    parts = [np.ravel(np.asarray(getattr(params, f.name), dtype=float)) for f in fields_of(type(params))]
    return np.concatenate(parts) if parts else np.zeros(0)
