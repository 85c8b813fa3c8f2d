"""Translation of a kernel's Python source to C99, keeping the evaluation order and Numba's semantics.

The kernels the engine runs are plain Python functions compiled by Numba. This module reads the
*same* source (``inspect.getsource`` of ``py_func``) and writes C that performs the same
floating-point operations in the same order, so that a host build with ``-std=c99
-ffp-contract=off`` gives the engine's results to the last bit.

The subset (anything else is refused with :class:`TranslationError`, naming the function and the
line):

* arguments: scalars, arrays of known length (the kernel contract's ``x``, ``u``, ``y`` and the
  array fields of ``p``), the named parameters ``p.<field>``; ``x.shape[0]`` and ``len(x)`` are
  constants of the block's structure;
* statements: assignment (also to array elements and tuple unpacking), augmented assignment,
  ``if``/``elif``/``else``, ``for`` over ``range(...)`` or over a tuple of constants, ``while``,
  ``break``, ``continue``, ``pass``, ``return`` (of a value or a tuple of values);
* expressions: ``+ - * / // % **``, comparisons (chains of names and constants), ``and``/``or``/
  ``not`` on conditions, ``a if c else b``, ``abs``, ``min``, ``max``, ``float``, ``int``, the
  functions of :mod:`math` listed in :data:`MATH`, and calls of other functions in the subset
  (specialised per argument types; constant arguments are folded, as Numba folds the closure
  constants of a kernel compiled for one order);
* names: locals, arguments, module or closure constants (``int``/``float``/``bool``), ``math.pi``,
  ``math.e``, ``math.inf``.

Semantics kept from Numba (``error_model="numpy"``):

* ``float ** int`` by repeated squaring (Numba's ``int_power``: ``r = 1; while e: if e & 1: r *= a;
  e >>= 1; a *= a``, ``1/r`` for a negative exponent), ``float ** float`` by ``pow``;
* ``int / int`` is true division in floating point; ``//`` and ``%`` on integers floor (Python's
  sign rules), and give 0 on a zero divisor (NumPy's error model) instead of raising;
* ``min(a, b)``/``max(a, b)`` return ``b`` only when ``b < a`` (``b > a``), as Python and Numba do
  (so NaN handling matches); ``abs`` on floats is ``fabs``;
* integer arithmetic is 64-bit (``int64_t``), integers meet reals by exact conversion;
* a ``for`` loop's variable keeps its last value after the loop.

In ``float`` mode the same C is written with ``float`` for every real, ``f``-suffixed literals and
the ``f`` functions of ``<math.h>`` (``sqrtf``, ``fabsf``, ``powf``, ...); integers stay 64-bit.
"""

from __future__ import annotations

import ast
import inspect
import math
import os
import re
import shlex
import shutil
import textwrap
import types
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["TranslationError", "Real", "Int", "Bool", "UInt", "Array", "Record", "Const", "Unit", "MATH",
           "MANDATORY_FLAGS", "OPT_FLAGS", "c_command", "c_compiler"]


class TranslationError(ValueError):
    """A kernel uses something outside the translatable subset; the message names the function and line."""


# --------------------------------------------------------------------------- types of values
@dataclass(frozen=True)
class Real:
    """A floating-point scalar (``double`` or ``float`` in C)."""


@dataclass(frozen=True)
class Int:
    """A 64-bit integer scalar."""


@dataclass(frozen=True)
class Bool:
    """A condition (``int`` 0/1 in C)."""


@dataclass(frozen=True)
class UInt:
    """A 64-bit unsigned integer scalar (``np.uint64``: wrapping arithmetic and bit operations)."""


@dataclass(frozen=True)
class Array:
    """A real array of fixed shape, passed by pointer (``mutable`` False: ``const``)."""

    shape: tuple[int, ...]
    mutable: bool


@dataclass(frozen=True)
class Record:
    """The named parameters ``p``: a C struct passed by ``const`` pointer; ``fields`` name → Real/Array."""

    ctype: str
    fields: tuple[tuple[str, Any], ...]

    def field(self, name: str) -> Any:
        return dict(self.fields).get(name)


@dataclass(frozen=True)
class Const:
    """A compile-time constant (folded into the code)."""

    value: Any


#: flags without which a build is not bit-exact (no fused multiply-add contraction)
MANDATORY_FLAGS = ("-std=c99", "-ffp-contract=off")
#: the default optimisation: -fno-math-errno drops sqrt's errno branch (no value changes; Numba sets no errno)
OPT_FLAGS = ("-O2", "-fno-math-errno")


def c_command() -> list[str] | None:
    """The command that runs the system C compiler: ``$CC`` (a program, a path with spaces included, or a
    command split as a shell splits it: ``"ccache gcc"``, ``"gcc -m64"``), else ``cc``, ``gcc`` or ``clang``;
    its program resolved on the PATH. None if none is found. A ``$CC`` that names no program (or has an
    unbalanced quote) is passed over with a warning that names it."""
    env = os.environ.get("CC")
    for cand in (env, "cc", "gcc", "clang"):
        if not cand or not cand.strip():
            continue
        if shutil.which(cand):
            return [shutil.which(cand)]
        try:
            words = shlex.split(cand)
        except ValueError:  # an unbalanced quote
            words = []
        if words and shutil.which(words[0]):
            return [shutil.which(words[0]), *words[1:]]
        if cand is env:
            warnings.warn(f"CC={env!r} names no program on the PATH; looking for cc, gcc or clang instead",
                          RuntimeWarning, stacklevel=2)
    return None


def c_compiler() -> str | None:
    """The system C compiler's program (the first word of :func:`c_command`), or None."""
    cmd = c_command()
    return cmd[0] if cmd else None


REAL, INT, BOOL, UINT = Real(), Int(), Bool(), UInt()
SCALARS = (REAL, INT, BOOL, UINT)

#: math functions and their C names (double; the float name adds ``f``); value = number of arguments
MATH = {"sqrt": 1, "fabs": 1, "pow": 2, "exp": 1, "log": 1, "log10": 1, "sin": 1, "cos": 1, "tan": 1,
        "asin": 1, "acos": 1, "atan": 1, "atan2": 2, "sinh": 1, "cosh": 1, "tanh": 1, "copysign": 2,
        "hypot": 2, "expm1": 1, "log1p": 1, "fmod": 2}
_MATH_BOOL = {"isnan": "isnan", "isinf": "isinf", "isfinite": "isfinite"}
_MATH_CONST = {"pi": math.pi, "e": math.e, "inf": math.inf, "tau": math.tau}
_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_BITOPS = {ast.BitXor: "^", ast.BitOr: "|", ast.BitAnd: "&", ast.LShift: "<<", ast.RShift: ">>"}
_CMPOPS = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}
_PYCMP = {ast.Lt: lambda a, b: a < b, ast.LtE: lambda a, b: a <= b, ast.Gt: lambda a, b: a > b,
          ast.GtE: lambda a, b: a >= b, ast.Eq: lambda a, b: a == b, ast.NotEq: lambda a, b: a != b}
_PYBIN = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b, ast.Mult: lambda a, b: a * b,
          ast.Div: lambda a, b: a / b, ast.FloorDiv: lambda a, b: a // b, ast.Mod: lambda a, b: a % b,
          ast.Pow: lambda a, b: a ** b}


def _scalar_of(value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return BOOL
    if isinstance(value, np.unsignedinteger):
        return UINT
    if isinstance(value, (int, np.integer)):
        return INT
    return REAL


def _unify(a: Any, b: Any) -> Any:
    """The type a variable assigned values of types ``a`` and ``b`` gets (Numba's unification)."""
    if a is None:
        return b
    if b is None or a == b:
        return a
    order = {BOOL: 0, INT: 1, REAL: 2}
    if a in order and b in order:
        return a if order[a] >= order[b] else b
    raise TypeError(f"{a} and {b}")


# --------------------------------------------------------------------------- the translation unit
@dataclass
class Unit:
    """The C functions written so far for one exported block: specialisations, runtime helpers.

    Parameters
    ----------
    prefix : str
        Prefix of every C name (the exported block's name).
    real : {"double", "float"}
        The C type of a real.
    """

    prefix: str
    real: str = "double"
    functions: dict[Any, tuple[str, str, Any]] = field(default_factory=dict)  # key -> (cname, code, return)
    order: list[Any] = field(default_factory=list)
    helpers: set[str] = field(default_factory=set)
    ops: dict[str, int] = field(default_factory=dict)
    linkage: str = "static"  # written before every function (the engine's loop asks for SM_INLINE)
    writers: set = field(default_factory=set)  # keys of the functions that write into an array they are given

    @property
    def fsuf(self) -> str:
        return "f" if self.real == "float" else ""

    def literal(self, v: Any) -> str:
        """A C literal that parses to exactly ``v``."""
        if isinstance(v, (bool, np.bool_)):
            return "1" if v else "0"
        if isinstance(v, np.unsignedinteger):
            return f"UINT64_C({int(v)})"
        if isinstance(v, (int, np.integer)):
            v = int(v)
            if not -(2**63) < v < 2**63:
                raise OverflowError(v)
            return f"INT64_C({v})" if abs(v) > 2**31 - 1 else str(v)
        v = float(v)
        if math.isnan(v):
            return f"((({self.real})0) / (({self.real})0))"
        if math.isinf(v):
            return ("-" if v < 0 else "") + ("HUGE_VALF" if self.real == "float" else "HUGE_VAL")
        text = repr(v)
        if "e" not in text and "." not in text:
            text += ".0"
        return text + self.fsuf

    def ctype(self, t: Any) -> str:
        """The C type of a scalar type."""
        return {REAL: self.real, INT: "int64_t", BOOL: "int", UINT: "uint64_t"}[t]

    def declaration(self, name: str, t: Any) -> str:
        """``name`` declared as a parameter or struct field holding ``t``: a scalar, or an array as a pointer to
        its first element (its rows, for more than one axis; ``const`` unless mutable)."""
        if t in SCALARS:
            return f"{self.ctype(t)} {name}"
        const = "" if t.mutable else "const "
        if len(t.shape) == 1:
            return f"{const}{self.real} *{name}"
        return f"{const}{self.real} (*{name})" + "".join(f"[{n}]" for n in t.shape[1:])

    def math(self, name: str) -> str:
        self.ops[name] = self.ops.get(name, 0) + 1
        return name + self.fsuf

    def translate(self, fn: Callable, args: tuple, *, cname: str | None = None, where: str = "") -> tuple[str, Any]:
        """C name and return type of ``fn`` specialised to ``args`` (types or :class:`Const`), translating it once."""
        py = getattr(fn, "py_func", fn)
        key = (py, args)
        if key not in self.functions:
            name = cname or f"{self.prefix}_{py.__name__.lstrip('_')}"
            taken = {c for c, _, _ in self.functions.values()}
            base, k = name, 1
            while name in taken:
                k += 1
                name = f"{base}_{k}"
            self.functions[key] = (name, "", None)  # recursion guard
            try:
                fn_ = _Function(self, py, args, name, where)
                code, ret = fn_.emit()
                if fn_.writes:
                    self.writers.add(key)
            except TranslationError:
                raise
            except (TypeError, ValueError, KeyError, AttributeError, IndexError, OverflowError) as err:
                raise TranslationError(f"{_who(py)}{where}: outside the translatable subset ({type(err).__name__}: "
                                       f"{err})") from None
            self.functions[key] = (name, code, ret)
            self.order.append(key)
        name, code, ret = self.functions[key]
        if not code:
            raise TranslationError(f"{_who(py)}: recursion is outside the translatable subset (C without recursion)")
        return name, ret

    def code(self) -> str:
        """Every function written, helpers first (each after the helpers it calls), callees before callers."""
        huge = "HUGE_VALF" if self.real == "float" else "HUGE_VAL"
        helpers: list[str] = []

        def add(h: str) -> None:
            for needed in _HELPER_NEEDS.get(h, ()):
                add(needed)
            if h not in helpers:
                helpers.append(h)

        for h in sorted(self.helpers):
            add(h)
        parts = [_HELPERS[h].replace("real", self.real).replace("RSUF", self.fsuf).replace("HUGEV", huge)
                 .replace("static ", f"{self.linkage} ", 1) for h in helpers]
        parts += [self.functions[k][1] for k in self.order]
        return "\n\n".join(parts)


_HELPERS = {
    "powi": """static real sm_powi(real a, int64_t b)
{
    /* Numba's float ** int: repeated squaring, 1/r for a negative exponent */
    real r = (real)1;
    int invert = b < 0;
    int64_t e = invert ? -b : b;
    if (e > 0x10000) {
        return powRSUF(a, (real)b);
    }
    while (e != 0) {
        if (e & 1) {
            r *= a;
        }
        e >>= 1;
        a *= a;
    }
    return invert ? (real)1 / r : r;
}""",
    "powhalf": """static real sm_powhalf(real x)
{
    /* x ** 0.5 with a constant exponent: LLVM's rewrite of pow(x, 0.5) without fast-math */
    return x == -HUGEV ? HUGEV : fabsRSUF(sqrtRSUF(x));
}""",
    "square": """static real sm_square(real x)
{
    /* x ** 2.0: LLVM's rewrite of pow(x, 2.0) */
    return x * x;
}""",
    "ipowi": """static int64_t sm_ipowi(int64_t a, int64_t e)
{
    /* int ** int (e >= 0), Numba's repeated squaring */
    int64_t r = 1;
    while (e != 0) {
        if (e & 1) {
            r *= a;
        }
        e >>= 1;
        a *= a;
    }
    return r;
}""",
    "floordiv": """static int64_t sm_floordiv(int64_t a, int64_t b)
{
    /* Python's a // b on integers; 0 for b == 0 (NumPy's error model) */
    int64_t q;
    if (b == 0) {
        return 0;
    }
    q = a / b;
    if ((a % b != 0) && ((a < 0) != (b < 0))) {
        q -= 1;
    }
    return q;
}""",
    "mod": """static int64_t sm_mod(int64_t a, int64_t b)
{
    /* Python's a % b on integers, a - b * (a // b) (sign of b); 0 for b == 0 (NumPy's error model).
       In uint64: b * (a // b) may leave int64 (a = INT64_MIN, b = 3) where the result does not */
    if (b == 0) {
        return 0;
    }
    return (int64_t)((uint64_t)a - (uint64_t)b * (uint64_t)sm_floordiv(a, b));
}""",
    "iabs": """static int64_t sm_iabs(int64_t a)
{
    return a < 0 ? -a : a;
}""",
}
#: helpers that call other helpers: those are written first
_HELPER_NEEDS = {"mod": ("floordiv",)}
# Python's min(a, b)/max(a, b): b only when b < a (b > a), so a NaN in b is never taken
_HELPERS.update({f"{p}{name}": f"static {t} sm_{p}{name}({t} a, {t} b)\n{{\n    return b {op} a ? b : a;\n}}"
                 for p, t in (("", "real"), ("i", "int64_t")) for name, op in (("max", ">"), ("min", "<"))})


def _same_code(a: types.CodeType, b: types.CodeType) -> bool:
    """Same bytecode, names and constants (nested functions compared the same way); line numbers aside."""
    fields = ("co_code", "co_names", "co_varnames", "co_freevars", "co_cellvars")
    if any(getattr(a, f) != getattr(b, f) for f in fields) or len(a.co_consts) != len(b.co_consts):
        return False
    for x, y in zip(a.co_consts, b.co_consts):
        if isinstance(x, types.CodeType) or isinstance(y, types.CodeType):
            if not (isinstance(x, types.CodeType) and isinstance(y, types.CodeType) and _same_code(x, y)):
                return False
        elif isinstance(x, str) and isinstance(y, str):  # a docstring, indented once more in the check
            if inspect.cleandoc(x) != inspect.cleandoc(y):
                return False
        elif type(x) is not type(y) or repr(x) != repr(y):  # 0.0 and -0.0, 1 and 1.0 differ
            return False
    return True


def _source_matches(fn: Callable, text: str) -> bool:
    """Whether ``text`` (a ``def``, from ``inspect``) compiles to ``fn``'s own code: the source is the one it runs.

    ``inspect`` finds source by file name and line number; for code given to ``exec`` under a file's name, or a
    file edited after the import, that is other text. The function is compiled inside a function that binds its
    free variables, so that they are closure cells as in the original.
    """
    code = fn.__code__
    free = code.co_freevars
    # module names stay imports (CPython compiles `math.sin(x)` differently for a name bound by an import)
    names = set()
    stack = [code]
    while stack:
        c = stack.pop()
        names.update(c.co_names)
        stack += [x for x in c.co_consts if isinstance(x, types.CodeType)]
    imports = "".join(f"import sys as {k}\n" for k in sorted(names)
                      if isinstance(fn.__globals__.get(k), types.ModuleType))
    head = imports + "def sm_outer():\n" + (f"    {', '.join(free)} = {', '.join(['None'] * len(free))}\n"
                                             if free else "")
    try:
        outer = compile(head + textwrap.indent(text, "    "), "<source check>", "exec")
    except SyntaxError:
        return False
    (body,) = [c for c in outer.co_consts if isinstance(c, types.CodeType)]
    found = [c for c in body.co_consts if isinstance(c, types.CodeType) and c.co_name == code.co_name]
    return len(found) == 1 and _same_code(found[0], code)


def _who(fn: Callable) -> str:
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', fn)}"


# --------------------------------------------------------------------------- one function
@dataclass
class _Var:
    """A local variable (``ctype`` Real/Int/Bool) or an argument (``ctype`` any, ``code`` its C text)."""

    type: Any
    code: str
    local: bool = False


class _Function:
    """One Python function specialised to its arguments' types, written as one C function."""

    def __init__(self, unit: Unit, fn: Callable, args: tuple, cname: str, where: str) -> None:
        self.unit, self.fn, self.args, self.cname = unit, fn, args, cname
        try:
            lines, self.first = inspect.getsourcelines(fn)
        except (OSError, TypeError):
            raise TranslationError(f"{_who(fn)}: its source is not available to translate") from None
        self.file = fn.__code__.co_filename
        text = textwrap.dedent("".join(lines))
        try:
            tree = ast.parse(text)
        except SyntaxError:
            tree = None
        node = tree.body[0] if tree is not None and tree.body else None
        if not isinstance(node, ast.FunctionDef) or not _source_matches(fn, text):
            raise TranslationError(f"{_who(fn)}: the source found for it ({self.file}, line {self.first}) is not "
                                   "the source it was compiled from (code given to exec or edited since)")
        self.node = node
        self.where = where
        self.env: dict[str, Any] = {}
        self.closure = dict(zip(fn.__code__.co_freevars, (c.cell_contents for c in (fn.__closure__ or ()))))
        self.ret: Any = None
        self.tuple_ret: int | None = None
        self._bind_args()
        self.locals: dict[str, Any] = {}
        self.tmp = 0
        self.loop_depth = 0
        self.writes = False  # stores into an array it is given (directly or through a callee)

    # -- errors ----------------------------------------------------------------
    def fail(self, node: ast.AST | None, why: str) -> TranslationError:
        line = self.first + getattr(node, "lineno", 1) - 1
        src = ast.unparse(node) if isinstance(node, ast.AST) else ""
        at = f" (line {line} of {self.file}: `{src}`)" if src else f" (line {line} of {self.file})"
        return TranslationError(f"{_who(self.fn)}{self.where}{at}: {why}")

    # -- arguments -------------------------------------------------------------
    def _bind_args(self) -> None:
        a = self.node.args
        if a.vararg or a.kwarg or a.kwonlyargs or a.posonlyargs:
            raise self.fail(self.node, "only plain positional arguments are translatable")
        names = [x.arg for x in a.args]
        if len(self.args) != len(names):
            raise self.fail(self.node, f"called with {len(self.args)} arguments, takes {len(names)}")
        self.params: list[tuple[str, Any]] = []
        for name, t in zip(names, self.args):
            if isinstance(t, Const):
                self.env[name] = t
            else:
                self.env[name] = _Var(t, cid(name))
                self.params.append((cid(name), t))

    def _cparam(self, name: str, t: Any) -> str:
        if t in SCALARS or isinstance(t, Array):
            return self.unit.declaration(name, t)
        if isinstance(t, Record):
            return f"const {t.ctype} *{name}"
        raise self.fail(self.node, f"argument {name} of type {t} is not translatable")

    # -- names -----------------------------------------------------------------
    def lookup(self, node: ast.Name) -> Any:
        name = node.id
        if name in self.env:
            return self.env[name]
        if name in self.closure:
            return self._external(node, self.closure[name])
        g = self.fn.__globals__
        if name in g:
            return self._external(node, g[name])
        import builtins

        if hasattr(builtins, name):
            return getattr(builtins, name)
        raise self.fail(node, f"name {name!r} is not defined")

    def _external(self, node: ast.AST, value: Any) -> Any:
        if isinstance(value, np.unsignedinteger):
            return Const(np.uint64(value))  # kept unsigned: its arithmetic wraps
        if isinstance(value, (bool, int, float, np.bool_, np.integer, np.floating)):
            return Const(value.item() if isinstance(value, np.generic) else value)
        if isinstance(value, tuple) and all(isinstance(v, (int, float, bool)) for v in value):
            return Const(value)
        return value  # a function or module, resolved where it is used

    # -- constants -------------------------------------------------------------
    def const(self, node: ast.AST) -> Any:
        """The Python value of ``node`` when it is a compile-time constant, else ``None``."""
        if isinstance(node, ast.Constant) and isinstance(node.value, (bool, int, float)):
            return node.value
        if isinstance(node, ast.Name):
            v = self.lookup(node)
            return v.value if isinstance(v, Const) and not isinstance(v.value, tuple) else None
        if isinstance(node, ast.Subscript):
            shape = self._shape_of(node.value)
            idx = self.const(node.slice)
            if shape is not None and isinstance(idx, int):
                return shape[idx]
            return None
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "len" \
                and len(node.args) == 1:
            t = self.typeof(node.args[0])
            return t.shape[0] if isinstance(t, Array) else None
        if isinstance(node, ast.UnaryOp):
            v = self.const(node.operand)
            if v is None:
                return None
            if isinstance(node.op, ast.USub):
                return -v
            if isinstance(node.op, ast.UAdd):
                return +v
            if isinstance(node.op, ast.Not):
                return not v
        if isinstance(node, ast.BinOp) and type(node.op) in _PYBIN:
            a, b = self.const(node.left), self.const(node.right)
            if a is None or b is None:
                return None
            if isinstance(node.op, (ast.FloorDiv, ast.Mod)) and b == 0:
                return None
            if isinstance(node.op, ast.Pow) and isinstance(a, int) and isinstance(b, int) and b < 0:
                return None
            if isinstance(node.op, ast.Div) and b == 0:
                return None
            if isinstance(node.op, ast.Pow) or isinstance(a, float) or isinstance(b, float):
                return None  # keep real arithmetic for the C code to do, in its order and precision
            if isinstance(a, np.unsignedinteger) or isinstance(b, np.unsignedinteger):
                return None  # wrapping arithmetic: the C code does it
            return _PYBIN[type(node.op)](a, b)
        if isinstance(node, ast.Compare):
            vals = [self.const(node.left)] + [self.const(c) for c in node.comparators]
            if any(v is None for v in vals):
                return None
            return all(_PYCMP[type(op)](a, b) for op, a, b in zip(node.ops, vals, vals[1:]))
        if isinstance(node, ast.BoolOp):
            vals = [self.const(v) for v in node.values]
            if any(v is None for v in vals):
                return None
            return all(vals) if isinstance(node.op, ast.And) else any(vals)
        return None

    def _shape_of(self, node: ast.AST) -> tuple[int, ...] | None:
        """``x.shape`` of an array argument (a tuple of ints), else None."""
        if isinstance(node, ast.Attribute) and node.attr == "shape":
            t = self.typeof(node.value)
            if isinstance(t, Array):
                return t.shape
        return None

    # -- types -----------------------------------------------------------------
    def typeof(self, node: ast.AST) -> Any:
        c = self.const(node)
        if c is not None:
            return _scalar_of(c)
        if isinstance(node, ast.Name):
            v = self.lookup(node)
            if isinstance(v, _Var):
                return v.type
            if isinstance(v, Const):
                return v
            raise self.fail(node, f"{node.id!r} is a {type(v).__name__}; only numbers, arrays and the "
                                  "parameters are values in the subset")
        if isinstance(node, ast.Attribute):
            if isinstance(node.value, ast.Name) and node.value.id in self.env:
                base = self.typeof(node.value)
                if isinstance(base, Record):
                    t = base.field(node.attr)
                    if t is None:
                        raise self.fail(node, f"the parameters have no field {node.attr!r} (fields: "
                                              f"{[n for n, _ in base.fields]})")
                    return t
            mod = self._module(node.value)
            if mod is math and node.attr in _MATH_CONST:
                return REAL
            raise self.fail(node, "attribute outside the subset (p.<field>, x.shape[i], math constants)")
        if isinstance(node, ast.Subscript):
            base = self.typeof(node.value)
            if isinstance(base, tuple) and isinstance(node.value, ast.Call):  # f(...)[k] of a tuple return
                k = self.const(node.slice)
                if isinstance(k, int) and -len(base) <= k < len(base):
                    return base[k]
                raise self.fail(node, "an element of a returned tuple needs a constant index")
            if isinstance(base, Array):
                nidx = len(node.slice.elts) if isinstance(node.slice, ast.Tuple) else 1
                if nidx == len(base.shape):
                    return REAL
                if nidx < len(base.shape):
                    return Array(base.shape[nidx:], base.mutable)
            raise self.fail(node, "subscript outside the subset (elements of arrays)")
        if isinstance(node, ast.BinOp):
            a, b = self.typeof(node.left), self.typeof(node.right)
            self._scalar(node.left, a)
            self._scalar(node.right, b)
            if UINT in (a, b) or type(node.op) in _BITOPS:
                if a != UINT or b != UINT or type(node.op) not in (*_BITOPS, ast.Add, ast.Sub, ast.Mult):
                    raise self.fail(node, "unsigned arithmetic is + - * and bit operations between two np.uint64 "
                                          "values (NumPy promotes a mix with int64 to float64)")
                return UINT
            if isinstance(node.op, ast.Div):
                return REAL
            if isinstance(node.op, ast.Pow):
                if a == INT and b == INT:
                    return INT
                return REAL
            if a == REAL or b == REAL:
                return REAL
            return INT
        if isinstance(node, ast.UnaryOp):
            t = self.typeof(node.operand)
            if isinstance(node.op, ast.Not):
                return BOOL
            return INT if t == BOOL else t
        if isinstance(node, (ast.Compare, ast.BoolOp)):
            return BOOL
        if isinstance(node, ast.IfExp):
            return _unify(self.typeof(node.body), self.typeof(node.orelse))
        if isinstance(node, ast.Call):
            return self._call(node, emit=False)[1]
        if isinstance(node, ast.Constant):
            raise self.fail(node, f"constant {node.value!r} is outside the subset (numbers and booleans)")
        raise self.fail(node, f"{type(node).__name__} expressions are outside the translatable subset")

    def _scalar(self, node: ast.AST, t: Any) -> None:
        if t not in SCALARS:
            raise self.fail(node, "arithmetic on a whole array is outside the subset (index its elements)")

    def _module(self, node: ast.AST) -> Any:
        if isinstance(node, ast.Name):
            try:
                v = self.lookup(node)
            except TranslationError:
                return None
            return v if isinstance(v, types.ModuleType) else None
        return None

    # -- expressions -----------------------------------------------------------
    def cast(self, code: str, have: Any, want: Any, node: ast.AST | None = None) -> str:
        """``code`` (of type ``have``) converted to ``want``; an array where a number goes is refused (at ``node``)."""
        if want in SCALARS and have not in SCALARS and not isinstance(have, Const):
            raise self.fail(node, f"an array ({have}) where a number is expected")
        if want == UINT and have != UINT:
            return f"((uint64_t)({code}))"
        if want == REAL and have in (INT, BOOL, UINT):
            return f"(({self.unit.real})({code}))"
        if want == INT and have == BOOL:
            return f"((int64_t)({code}))"
        return code

    def expr(self, node: ast.AST, want: Any = None) -> str:
        """C text of ``node``, converted to ``want`` (a scalar type) when given."""
        t = self.typeof(node)
        code = self._expr(node, t)
        return self.cast(code, t, want, node) if want is not None else code

    def _expr(self, node: ast.AST, t: Any) -> str:
        c = self.const(node)
        if c is not None:
            return self.unit.literal(c)
        if isinstance(node, ast.Name):
            return self.lookup(node).code
        if isinstance(node, ast.Attribute):
            if isinstance(node.value, ast.Name) and node.value.id in self.env \
                    and isinstance(self.typeof(node.value), Record):
                return f"{self.lookup(node.value).code}->{cid(node.attr)}"
            return self.unit.literal(_MATH_CONST[node.attr])
        if isinstance(node, ast.Subscript):
            base = self.typeof(node.value)
            if isinstance(base, tuple):  # f(...)[k]: the call writes every element, the expression is one
                call = self._call_stmt(node.value, in_expression=True)
                tmps = list(self.locals)[-len(base):]
                return f"({call}, {tmps[self.const(node.slice)]})"
            idx = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
            code = self.expr(node.value)
            for axis, i in enumerate(idx):
                code += f"[{self._index(i, base.shape[axis])}]"
            return code
        if isinstance(node, ast.BinOp):
            return self._binop(node, t)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.Not):
                return f"(!{self.expr(node.operand, BOOL)})"
            sign = "-" if isinstance(node.op, ast.USub) else "+"
            if isinstance(node.op, ast.Invert):
                raise self.fail(node, "bitwise ~ is outside the subset")
            return f"({sign}{self.expr(node.operand, t)})"
        if isinstance(node, ast.Compare):
            return self._compare(node)
        if isinstance(node, ast.BoolOp):
            op = " && " if isinstance(node.op, ast.And) else " || "
            parts = []
            for v in node.values:
                if self.typeof(v) != BOOL:
                    raise self.fail(v, "`and`/`or` on non-conditions is outside the subset (they return an operand)")
                parts.append(self.expr(v))
            return "(" + op.join(parts) + ")"
        if isinstance(node, ast.IfExp):
            cond = self.const(node.test)
            if cond is not None:  # folded, as Numba prunes a branch on a constant
                return self.expr(node.body if cond else node.orelse, t)
            return f"({self.expr(node.test, BOOL)} ? {self.expr(node.body, t)} : {self.expr(node.orelse, t)})"
        if isinstance(node, ast.Call):
            return self._call(node, emit=True)[0]
        raise self.fail(node, f"{type(node).__name__} is outside the translatable subset")

    def _index(self, node: ast.AST, n: int) -> str:
        c = self.const(node)
        if c is not None:
            if not isinstance(c, int) or isinstance(c, bool):
                raise self.fail(node, "an index must be an integer")
            if c < 0:
                c += n
            if not 0 <= c < n:
                raise self.fail(node, f"index {c} is out of range for an axis of length {n}")
            return str(c)
        if self.typeof(node) != INT:
            raise self.fail(node, "an index must be an integer")
        return self.expr(node)

    def _binop(self, node: ast.BinOp, t: Any) -> str:
        a, b = self.typeof(node.left), self.typeof(node.right)
        op = type(node.op)
        if t == UINT:
            sym = _BINOPS.get(op) or _BITOPS[op]
            return f"({self.expr(node.left, UINT)} {sym} {self.expr(node.right, UINT)})"
        if op in _BINOPS:
            want = REAL if (op is ast.Div or REAL in (a, b)) else INT
            self.unit.ops[_BINOPS[op]] = self.unit.ops.get(_BINOPS[op], 0) + 1
            return f"({self.expr(node.left, want)} {_BINOPS[op]} {self.expr(node.right, want)})"
        if op is ast.Pow:
            if b == INT or b == BOOL:
                if a == INT:
                    ce = self.const(node.right)
                    if ce is None or ce < 0:
                        raise self.fail(node, "int ** int needs a constant exponent >= 0 (else Numba's result "
                                              "type changes)")
                    self.unit.helpers.add("ipowi")
                    return f"sm_ipowi({self.expr(node.left, INT)}, {self.expr(node.right, INT)})"
                self.unit.helpers.add("powi")
                self.unit.ops["powi"] = self.unit.ops.get("powi", 0) + 1
                return f"sm_powi({self.expr(node.left, REAL)}, {self.expr(node.right, INT)})"
            return self._pow(node.left, node.right)
        if op in (ast.FloorDiv, ast.Mod):
            if a == REAL or b == REAL:
                raise self.fail(node, "// and % on reals are outside the subset (use math.floor / math.fmod)")
            name = "floordiv" if op is ast.FloorDiv else "mod"
            self.unit.helpers.add(name)
            return f"sm_{name}({self.expr(node.left, INT)}, {self.expr(node.right, INT)})"
        raise self.fail(node, f"operator {type(node.op).__name__} is outside the subset")

    def _pow(self, base: ast.AST, expo: ast.AST) -> str:
        """``base ** expo`` on reals as Numba's LLVM rewrites a constant exponent (without fast-math).

        ``x ** 0.5`` becomes ``x == -inf ? inf : fabs(sqrt(x))``, ``x ** 1.0`` is ``x``, ``x ** 2.0`` is
        ``x * x``, ``x ** -1.0`` is ``1 / x`` and ``x ** 0.0`` is 1; any other exponent calls ``pow``.
        (An exponent that only a loop unrolled by LLVM makes constant is not seen here: kernels take
        such powers through ``upow``, which selects ``sqrt`` itself.)
        """
        c = self.const(expo)
        x = self.expr(base, REAL)
        if isinstance(c, float) and c in (0.5, 1.0, 2.0, -1.0, 0.0):
            if c == 0.5:
                self.unit.helpers.add("powhalf")
                self.unit.math("sqrt")  # counted
                return f"sm_powhalf({x})"
            if c == 1.0:
                return x
            if c == 2.0:
                self.unit.helpers.add("square")
                return f"sm_square({x})"
            if c == -1.0:
                return f"({self.unit.literal(1.0)} / {x})"
            return f"((void)({x}), {self.unit.literal(1.0)})"
        return f"{self.unit.math('pow')}({x}, {self.expr(expo, REAL)})"

    def _compare(self, node: ast.Compare) -> str:
        operands = [node.left, *node.comparators]
        if len(operands) > 2:
            for mid in operands[1:-1]:
                if not isinstance(mid, (ast.Name, ast.Constant)):
                    raise self.fail(node, "a chained comparison's middle terms must be names or constants")
        parts = []
        for op, a, b in zip(node.ops, operands, operands[1:]):
            if type(op) not in _CMPOPS:
                raise self.fail(node, f"comparison {type(op).__name__} is outside the subset")
            ta, tb = self.typeof(a), self.typeof(b)
            if (UINT in (ta, tb)) and ta != tb:
                raise self.fail(node, "a comparison of np.uint64 with another kind of number (Numba compares them "
                                      "as float64): convert one side")
            want = REAL if REAL in (ta, tb) else UINT if ta == UINT else INT
            parts.append(f"({self.expr(a, want)} {_CMPOPS[type(op)]} {self.expr(b, want)})")
        return parts[0] if len(parts) == 1 else "(" + " && ".join(parts) + ")"

    def _call(self, node: ast.Call, emit: bool) -> tuple[str, Any]:
        """``(code, type)`` of a call that returns a value (``code`` is empty when ``emit`` is False)."""
        if node.keywords:
            raise self.fail(node, "keyword arguments are outside the subset")
        f = node.func
        mod = self._module(f.value) if isinstance(f, ast.Attribute) else None
        if isinstance(f, ast.Name) and isinstance(self.lookup(f), types.ModuleType):
            raise self.fail(node, "call of the math module itself")
        if mod is np and f.attr == "uint64" and len(node.args) == 1:  # Numba: fptoui / a bit cast of an int64
            c = self.const(node.args[0])
            if isinstance(c, int) and not isinstance(c, bool):
                if not 0 <= c < 2**64:
                    raise self.fail(node, f"np.uint64({c}) is out of range")
                return (self.unit.literal(np.uint64(c)) if emit else "", UINT)
            return (self.expr(node.args[0], UINT) if emit else "", UINT)
        if mod is not None:
            if mod is not math:
                raise self.fail(node, f"calls into {mod.__name__} are outside the subset (math, np.uint64)")
            return self._math(node, f.attr, emit)
        if isinstance(f, ast.Name):
            target = self.lookup(f)
            if isinstance(target, types.BuiltinFunctionType) and getattr(target, "__module__", "") == "math":
                return self._math(node, target.__name__, emit)
            if target in (abs, min, max, float, int, len):
                return self._builtin(node, target, emit)
            if callable(target) and not isinstance(target, (type, types.BuiltinFunctionType)):
                return self._helper(node, target, emit)
        raise self.fail(node, "call outside the subset (math functions, abs/min/max/float/int, kernel helpers)")

    def _math(self, node: ast.Call, name: str, emit: bool) -> tuple[str, Any]:
        if name in _MATH_BOOL:
            return (f"{_MATH_BOOL[name]}({self.expr(node.args[0], REAL)})" if emit else "", BOOL)
        if name in ("floor", "ceil", "trunc"):
            # Numba: math.floor(float) -> int64
            return (f"((int64_t){self.unit.math(name)}({self.expr(node.args[0], REAL)}))" if emit else "", INT)
        if name not in MATH or len(node.args) != MATH[name]:
            raise self.fail(node, f"math.{name} with {len(node.args)} arguments is outside the subset "
                                  f"(math: {sorted(MATH)}, isnan/isinf/isfinite, floor/ceil/trunc)")
        if not emit:
            return "", REAL
        if name == "pow":
            return self._pow(node.args[0], node.args[1]), REAL
        return f"{self.unit.math(name)}(" + ", ".join(self.expr(a, REAL) for a in node.args) + ")", REAL

    def _builtin(self, node: ast.Call, fn: Any, emit: bool) -> tuple[str, Any]:
        ts = [self.typeof(a) for a in node.args]
        if fn is len:
            raise self.fail(node, "len() of something that is not an array argument")
        if fn is abs and len(ts) == 1:
            if ts[0] == INT:
                self.unit.helpers.add("iabs")
                return (f"sm_iabs({self.expr(node.args[0])})" if emit else "", INT)
            return (f"{self.unit.math('fabs')}({self.expr(node.args[0], REAL)})" if emit else "", REAL)
        if fn is float and len(ts) == 1:
            return (self.expr(node.args[0], REAL) if emit else "", REAL)
        if fn is int and len(ts) == 1:
            return (f"((int64_t)({self.expr(node.args[0])}))" if emit else "", INT)
        if fn in (min, max) and len(ts) >= 2:
            if UINT in ts:
                raise self.fail(node, f"{fn.__name__}() of np.uint64 values is outside the subset")
            t = REAL if REAL in ts else INT
            name = ("" if t == REAL else "i") + fn.__name__
            self.unit.helpers.add(name)
            if not emit:
                return "", t
            code = self.expr(node.args[0], t)
            for a in node.args[1:]:
                code = f"sm_{name}({code}, {self.expr(a, t)})"
            return code, t
        raise self.fail(node, f"{fn.__name__}() with these arguments is outside the subset")

    def _arg_spec(self, node: ast.AST) -> Any:
        c = self.const(node)
        if c is not None:
            return Const(c)
        t = self.typeof(node)
        if isinstance(t, Const):
            return t
        return t

    def _callee(self, node: ast.Call, target: Callable, in_expression: bool) -> tuple[str, Any, list]:
        """A kernel helper called at ``node``: its C name and return type (translated for the argument types,
        defaults folded as constants) and the C text of the arguments that are not constants."""
        py = getattr(target, "py_func", target)
        if not isinstance(py, types.FunctionType):
            raise self.fail(node, f"call of {target!r}, which is not a Python function")
        params = list(inspect.signature(py).parameters.values())
        given = list(node.args)
        if len(given) > len(params):
            raise self.fail(node, f"{py.__name__} takes {len(params)} arguments, {len(given)} given")
        specs = [self._arg_spec(a) for a in given]
        for prm in params[len(given):]:
            if prm.default is inspect.Parameter.empty:
                raise self.fail(node, f"{py.__name__}: argument {prm.name!r} missing")
            specs.append(Const(prm.default))
        cname, ret = self.unit.translate(py, tuple(specs), where=self.where)
        self._check_writer(node, py, specs, in_expression=in_expression)
        return cname, ret, [(a, s) for a, s in zip(given, specs) if not isinstance(s, Const)]

    def _helper(self, node: ast.Call, target: Callable, emit: bool) -> tuple[str, Any]:
        cname, ret, args = self._callee(node, target, in_expression=True)
        if isinstance(ret, tuple) and emit:
            raise self.fail(node, f"{getattr(target, '__name__', target)} returns a tuple: unpack it in an "
                                  "assignment (a, b = f(...))")
        if not emit:
            return "", ret
        return f"{cname}({', '.join(self.expr(a) for a, _ in args)})", ret

    def _check_writer(self, node: ast.AST, py: Callable, specs: list, *, in_expression: bool) -> None:
        """A callee that writes an array given to it: this function writes too; inside an expression, refused
        (C leaves the order of an expression's operands open, Python reads them left to right)."""
        if (py, tuple(specs)) in self.unit.writers and any(isinstance(s, Array) and s.mutable for s in specs):
            if in_expression:
                raise self.fail(node, f"{py.__name__} writes an array it is given and is called inside an "
                                      "expression: call it in a statement of its own")
            self.writes = True

    # -- statements --------------------------------------------------------------
    def emit(self) -> tuple[str, Any]:
        body = [s for s in self.node.body]
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                and isinstance(body[0].value.value, str):
            body = body[1:]  # the docstring
        self._infer(body)
        self._infer(body)  # twice: a use before a later, wider assignment (loops) sees the unified type
        lines: list[str] = []
        self.block(body, lines, 1)
        ret = self.ret
        decls = []
        text = "\n".join(lines)
        for name, t in self.locals.items():
            uses = len(re.findall(rf"\b{name}\b", text))
            if not uses:
                continue  # assigned only in a branch folded away
            ctype = self.unit.ctype(t)
            decls.append(f"    {ctype} {name} = {self.unit.literal(0 if t != REAL else 0.0)};")
            if uses == len(re.findall(rf"^\s*{name} = ", text, flags=re.M)):
                decls.append(f"    (void){name};  /* set, read only in a branch folded away */")
        params = [self._cparam(n, t) for n, t in self.params]
        decls += [f"    (void){n};" for n, _ in self.params if not re.search(rf"\b{n}\b", text)]  # the contract's
        if isinstance(ret, tuple):
            params += [f"{self.unit.ctype(t)} *sm_ret{i}" for i, t in enumerate(ret)]
            rtype = "void"
        else:
            rtype = "void" if ret is None else self.unit.ctype(ret)
        head = f"{self.unit.linkage} {rtype} {self.cname}({', '.join(params) or 'void'})"
        src = f"/* {_who(self.fn)}, line {self.first} */"
        return "\n".join([src, head, "{", *decls, *lines, "}"]), ret

    def _declare(self, node: ast.AST, name: str, t: Any, value: ast.AST | None = None) -> None:
        if isinstance(t, Array) and value is not None and isinstance(value, (ast.Attribute, ast.Name)):
            pass
        elif name in self.env and not (isinstance(self.env[name], _Var) and self.env[name].local):
            cur = self.env[name]
            if isinstance(cur, _Var) and cur.type == t:
                return  # an argument re-assigned (a local copy in C)
            raise self.fail(node, f"{name!r} is an argument or constant; re-binding it to a {t} is outside "
                                  "the subset")
        if isinstance(t, Array) and value is not None:
            prev = self.env.get(name)
            code = self.expr(value)
            if isinstance(prev, _Var) and (prev.local or prev.code != code):
                raise self.fail(node, f"{name!r} names two different arrays; an array local is one alias")
            self.env[name] = _Var(t, code)  # an alias: `k = p.k` writes nothing
            return
        if t not in SCALARS:
            raise self.fail(node, f"{name!r} would hold {t}; local variables hold numbers in the subset")
        try:
            u = _unify(self.locals.get(cid(name)), t)
        except TypeError:
            raise self.fail(node, f"{name!r} holds values of two kinds") from None
        self.locals[cid(name)] = u
        self.env[name] = _Var(u, cid(name), local=True)

    def _infer(self, body: list) -> None:
        """Types of the locals, from their assignments in order (no code written)."""
        for node in body:
            if isinstance(node, ast.Assign):
                self._infer_assign(node)
            elif isinstance(node, ast.AugAssign) and isinstance(node.target, ast.Name):
                self._declare(node, node.target.id, self.typeof(ast.BinOp(node.target, node.op, node.value)))
            elif isinstance(node, ast.For):
                self._infer_for(node)
                self._infer(node.body)
            elif isinstance(node, ast.If):
                c = self.const(node.test)
                if c is None or c:
                    self._infer(node.body)
                if c is None or not c:
                    self._infer(node.orelse)
            elif isinstance(node, ast.While):
                self._infer(node.body)
            elif isinstance(node, ast.Return) and node.value is not None:
                self._infer_return(node)

    def _infer_assign(self, node: ast.Assign) -> None:
        if len(node.targets) != 1:
            raise self.fail(node, "chained assignment a = b = c is outside the subset")
        tgt, val = node.targets[0], node.value
        if isinstance(tgt, ast.Name):
            self._declare(node, tgt.id, self._value_type(val, node), val)
        elif isinstance(tgt, ast.Tuple):
            if isinstance(val, ast.Tuple):
                if len(val.elts) != len(tgt.elts):
                    raise self.fail(node, "unpacking of unequal lengths")
                kinds = [self._value_type(v, node) for v in val.elts]
            elif isinstance(val, ast.Call):
                ret = self.typeof(val)
                if not isinstance(ret, tuple) or len(ret) != len(tgt.elts):
                    raise self.fail(node, "the call does not return a tuple of that length")
                kinds = list(ret)
            else:
                raise self.fail(node, "unpacking of something other than a tuple or a call")
            for e, k in zip(tgt.elts, kinds):
                if isinstance(e, ast.Name) and e.id != "_":
                    self._declare(node, e.id, k)

    def _value_type(self, val: ast.AST, node: ast.AST) -> Any:
        t = self.typeof(val)
        if isinstance(t, Const):
            t = _scalar_of(t.value)
        if isinstance(t, tuple):
            raise self.fail(node, "a tuple value must be unpacked (a, b = f(...))")
        return t

    def _infer_for(self, node: ast.For) -> None:
        if not isinstance(node.target, ast.Name):
            raise self.fail(node, "a for loop's target must be one name")
        if node.orelse:
            raise self.fail(node, "for ... else is outside the subset")
        items = self._tuple_items(node.iter)
        if items is not None:
            self._declare(node, node.target.id, _scalar_of(items[0]) if items else INT)
        else:
            self._range(node.iter)
            self._declare(node, node.target.id, INT)

    def _infer_return(self, node: ast.Return) -> None:
        if isinstance(node.value, ast.Tuple):
            kinds = tuple(self._value_type(v, node) for v in node.value.elts)
            if self.ret is not None and (not isinstance(self.ret, tuple) or len(self.ret) != len(kinds)):
                raise self.fail(node, "returns of different shapes")
            self.ret = kinds if self.ret is None else tuple(_unify(a, b) for a, b in zip(self.ret, kinds))
        else:
            t = self._value_type(node.value, node)
            if isinstance(self.ret, tuple):
                raise self.fail(node, "returns of different shapes")
            self.ret = _unify(self.ret, t)

    def _tuple_items(self, node: ast.AST) -> tuple | None:
        if isinstance(node, ast.Tuple):
            vals = [self.const(e) for e in node.elts]
            if all(v is not None for v in vals):
                return tuple(vals)
            raise self.fail(node, "a loop over a tuple needs constant items")
        if isinstance(node, ast.Name):
            v = self.lookup(node)
            if isinstance(v, Const) and isinstance(v.value, tuple):
                return v.value
        return None

    def _range(self, node: ast.AST) -> tuple[ast.AST, ast.AST, int]:
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "range"
                and self.lookup(node.func) is range and 1 <= len(node.args) <= 3 and not node.keywords):
            raise self.fail(node, "a for loop runs over range(...) or a tuple of constants")
        a = node.args
        start = a[0] if len(a) >= 2 else ast.Constant(0)
        stop = a[1] if len(a) >= 2 else a[0]
        step = 1
        if len(a) == 3:
            step = self.const(a[2])
            if not isinstance(step, int) or step == 0:
                raise self.fail(node, "range's step must be a nonzero integer constant")
        for e in (start, stop):
            if self.typeof(e) not in (INT, BOOL):
                raise self.fail(node, "range bounds must be integers")
        return start, stop, step

    def new_tmp(self, t: Any) -> str:
        self.tmp += 1
        name = f"sm_t{self.tmp}"
        self.locals[name] = t
        return name

    def block(self, body: list, out: list[str], depth: int) -> None:
        for node in body:
            self.stmt(node, out, depth)

    def stmt(self, node: ast.AST, out: list[str], depth: int) -> None:
        ind = "    " * depth
        if isinstance(node, ast.Expr):
            if isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
                return
            if isinstance(node.value, ast.Call):
                code = self._call_stmt(node.value)
                out.append(f"{ind}{code};")
                return
            raise self.fail(node, "an expression statement that is not a call")
        if isinstance(node, ast.Pass):
            return
        if isinstance(node, ast.Assign):
            self._assign(node, node.targets[0], node.value, out, ind)
            return
        if isinstance(node, ast.AugAssign):
            value = ast.BinOp(left=_load(node.target), op=node.op, right=node.value)
            ast.copy_location(value, node)
            self._assign(node, node.target, value, out, ind)
            return
        if isinstance(node, ast.If):
            c = self.const(node.test)
            if c is not None:  # folded (a compile-time flag)
                self.block(node.body if c else node.orelse, out, depth)
                return
            out.append(f"{ind}if ({self._cond(node.test)}) {{")
            self.block(node.body, out, depth + 1)
            orelse = node.orelse
            while len(orelse) == 1 and isinstance(orelse[0], ast.If) and self.const(orelse[0].test) is None:
                out.append(f"{ind}}} else if ({self._cond(orelse[0].test)}) {{")
                self.block(orelse[0].body, out, depth + 1)
                orelse = orelse[0].orelse
            if orelse:
                out.append(f"{ind}}} else {{")
                self.block(orelse, out, depth + 1)
            out.append(f"{ind}}}")
            return
        if isinstance(node, ast.For):
            self._for(node, out, depth)
            return
        if isinstance(node, ast.While):
            if node.orelse:
                raise self.fail(node, "while ... else is outside the subset")
            out.append(f"{ind}while ({self._cond(node.test)}) {{")
            self.loop_depth += 1
            self.block(node.body, out, depth + 1)
            self.loop_depth -= 1
            out.append(f"{ind}}}")
            return
        if isinstance(node, (ast.Break, ast.Continue)):
            if not self.loop_depth:
                raise self.fail(node, "break/continue outside a loop")
            out.append(f"{ind}{'break' if isinstance(node, ast.Break) else 'continue'};")
            return
        if isinstance(node, ast.Return):
            self._return(node, out, ind)
            return
        raise self.fail(node, f"{type(node).__name__} statements are outside the translatable subset "
                              "(kernels do not raise, allocate or print)")

    def _cond(self, node: ast.AST) -> str:
        t = self.typeof(node)
        if t == BOOL:
            return self.expr(node)
        if t == INT:
            return f"({self.expr(node)} != 0)"
        if t == REAL:
            return f"({self.expr(node)} != {self.unit.literal(0.0)})"
        raise self.fail(node, "a condition must be a number or a comparison")

    def _call_stmt(self, node: ast.Call, in_expression: bool = False) -> str:
        f = node.func
        target = self.lookup(f) if isinstance(f, ast.Name) else None
        if target is None or not callable(target) or target in (abs, min, max, float, int, len):
            raise self.fail(node, "a call statement must call a kernel helper")
        cname, ret, given = self._callee(node, target, in_expression)
        args = [self.expr(a) for a, _ in given]
        if isinstance(ret, tuple):
            args += [f"&{self.new_tmp(t)}" for t in ret]
        return f"{cname}({', '.join(args)})"

    def _store(self, node: ast.AST, tgt: ast.AST, code: str, t: Any, out: list[str], ind: str) -> None:
        if isinstance(tgt, ast.Name):
            v = self.env.get(tgt.id)
            if not isinstance(v, _Var):
                raise self.fail(node, f"cannot assign to {tgt.id!r}")
            out.append(f"{ind}{v.code} = {self.cast(code, t, v.type, node)};")
            return
        if isinstance(tgt, ast.Subscript):
            base = self.typeof(tgt.value)
            if not isinstance(base, Array):
                raise self.fail(node, "assignment to a subscript of something that is not an array")
            if not base.mutable:
                raise self.fail(node, "assignment to an array the kernel only reads (u, p and a plant's x in its "
                                      "output are read-only in the contract)")
            self.writes = True
            out.append(f"{ind}{self.expr(tgt)} = {self.cast(code, t, REAL, node)};")
            return
        raise self.fail(node, f"assignment target {ast.unparse(tgt)} is outside the subset")

    def _assign(self, node: ast.AST, tgt: ast.AST, val: ast.AST, out: list[str], ind: str) -> None:
        if isinstance(tgt, ast.Tuple):
            if isinstance(val, ast.Call):
                code = self._call_stmt(val)
                ret = self.typeof(val)
                # the call wrote into fresh temporaries (the last len(ret) locals); copy them out
                tmps = list(self.locals)[-len(ret):]
                out.append(f"{ind}{code};")
                for e, tmp, t in zip(tgt.elts, tmps, ret):
                    if isinstance(e, ast.Name) and e.id == "_":
                        continue
                    self._store(node, e, tmp, t, out, ind)
                return
            names = {e.id for e in ast.walk(tgt) if isinstance(e, ast.Name)}
            reads = {e.id for e in ast.walk(val) if isinstance(e, ast.Name)}
            codes = [(self.expr(v), self.typeof(v)) for v in val.elts]
            if names & reads or any(isinstance(e, ast.Subscript) for e in tgt.elts):
                staged = []
                for (code, t) in codes:
                    tmp = self.new_tmp(t if t in SCALARS else REAL)
                    out.append(f"{ind}{tmp} = {code};")
                    staged.append((tmp, t))
                codes = staged
            for e, (code, t) in zip(tgt.elts, codes):
                if isinstance(e, ast.Name) and e.id == "_":
                    continue
                self._store(node, e, code, t, out, ind)
            return
        t = self.typeof(val)
        if isinstance(t, Const):
            t = _scalar_of(t.value)
        if isinstance(t, Array) and isinstance(tgt, ast.Name):
            return  # an alias of an array argument (bound when the types were inferred)
        self._store(node, tgt, self.expr(val), t, out, ind)

    def _for(self, node: ast.For, out: list[str], depth: int) -> None:
        ind = "    " * depth
        var = self.env[node.target.id].code
        vt = self.env[node.target.id].type
        items = self._tuple_items(node.iter)
        i = self.new_tmp(INT)
        if items is not None:
            out.append(f"{ind}for ({i} = 0; {i} < {len(items)}; {i}++) {{")
            t = _scalar_of(items[0]) if items else INT
            lits = ", ".join(self.cast(self.unit.literal(v), _scalar_of(v), t) for v in items)
            ctype = self.unit.ctype(t)
            out.append(f"{ind}    static const {ctype} sm_items[{len(items)}] = {{{lits}}};")
            out.append(f"{ind}    {var} = {self.cast(f'sm_items[{i}]', t, vt)};")
        else:
            start, stop, step = self._range(node.iter)
            end = self.new_tmp(INT)
            out.append(f"{ind}{end} = {self.expr(stop, INT)};")
            cmp = "<" if step > 0 else ">"
            out.append(f"{ind}for ({i} = {self.expr(start, INT)}; {i} {cmp} {end}; {i} += {step}) {{")
            out.append(f"{ind}    {var} = {i};")
        self.loop_depth += 1
        self.block(node.body, out, depth + 1)
        self.loop_depth -= 1
        out.append(f"{ind}}}")

    def _return(self, node: ast.Return, out: list[str], ind: str) -> None:
        if node.value is None or (isinstance(node.value, ast.Constant) and node.value.value is None):
            if self.ret is not None:
                raise self.fail(node, "a bare return in a function that returns a value")
            out.append(f"{ind}return;")
            return
        if isinstance(self.ret, tuple):
            vals = node.value.elts if isinstance(node.value, ast.Tuple) else None
            if vals is None:
                raise self.fail(node, "return a tuple literal")
            codes = [self.expr(v, t) for v, t in zip(vals, self.ret)]
            for k, code in enumerate(codes):
                out.append(f"{ind}*sm_ret{k} = {code};")
            out.append(f"{ind}return;")
            return
        out.append(f"{ind}return {self.expr(node.value, self.ret)};")


def _load(target: ast.AST) -> ast.AST:
    """``target`` (a Name or Subscript store) as an expression that reads it."""
    node = ast.parse(ast.unparse(target), mode="eval").body
    for n in ast.walk(node):
        ast.copy_location(n, target)
    return node


#: C99 keywords and names of <math.h>/<stdint.h> a Python identifier may spell
C_RESERVED = frozenset("""auto break case char const continue default do double else enum extern float for goto if
inline int long register restrict return short signed sizeof static struct switch typedef union unsigned void
volatile while _Bool _Complex _Imaginary int64_t int32_t uint64_t uint32_t real""".split()) | frozenset(MATH) | {
    "isnan", "isinf", "isfinite", "floor", "ceil", "trunc", "HUGE_VAL", "INFINITY", "NAN"}


def cid(name: str) -> str:
    """``name`` as a C identifier: a C keyword or library name gets a trailing underscore."""
    return name + "_" if name in C_RESERVED or name.startswith("sm_") else name
