"""A restricted parser for expressions typed as text (``sigma="delta - 0.744"``): never ``eval``.

SymPy's ``sympify`` evaluates its string with Python's ``eval``, so a text
such as ``"__import__('os').system(...)"`` would run a command. Here the text
is parsed with :mod:`ast` and only arithmetic is rebuilt as a SymPy
expression: numbers, the names the caller allows (a plant's states,
parameters, outputs and ``t``), ``+ - * / **``, unary signs and the usual
functions below. Anything else is refused by name.
"""

from __future__ import annotations

import ast
import operator
from collections.abc import Mapping
from typing import Any

__all__ = ["parse_expression", "FUNCTIONS"]

#: Functions a text may call, by the name it uses.
FUNCTIONS = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "log", "sqrt",
             "Abs", "abs", "sign", "Min", "Max", "min", "max")
_CONSTANTS = ("pi", "E")
_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
           ast.Pow: operator.pow}


def parse_expression(sp: Any, text: str, names: Mapping[str, Any], *, what: str) -> Any:
    """The SymPy expression of ``text``, built from ``names`` and :data:`FUNCTIONS` only.

    Raises
    ------
    ValueError
        Naming the construct or the name that is not allowed (``what`` says whose text it is).

    Examples
    --------
    >>> import sympy as sp
    >>> d = sp.Symbol("delta")
    >>> parse_expression(sp, "2*delta - sin(delta)**2", {"delta": d}, what="sigma")
    2*delta - sin(delta)**2
    >>> parse_expression(sp, "__import__('os')", {"delta": d}, what="sigma")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: sigma: '__import__' is not allowed (use the names ['delta'], numbers, + - * / **, and the ...)
    """
    allowed = (f"use the names {sorted(names)}, numbers, + - * / **, and the functions {', '.join(FUNCTIONS)}")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as err:
        raise ValueError(f"{what}={text!r} does not parse ({err.msg})") from None

    def refuse(label: str):
        raise ValueError(f"{what}: {label} is not allowed ({allowed})")

    def build(node: ast.AST) -> Any:
        if isinstance(node, ast.Expression):
            return build(node.body)
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                refuse(f"the constant {node.value!r}")
            return sp.Integer(node.value) if isinstance(node.value, int) else sp.Float(node.value)
        if isinstance(node, ast.Name):
            if node.id in names:
                return names[node.id]
            if node.id in _CONSTANTS:
                return getattr(sp, node.id)
            refuse(f"the unknown name {node.id!r}")
        if isinstance(node, ast.BinOp):
            op = _BINARY.get(type(node.op))
            if op is None:
                refuse("'^' (write powers as **)" if isinstance(node.op, ast.BitXor) else
                       f"the operator {type(node.op).__name__}")
            return op(build(node.left), build(node.right))
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
            return (operator.neg if isinstance(node.op, ast.USub) else operator.pos)(build(node.operand))
        if isinstance(node, ast.Call):
            fname = node.func.id if isinstance(node.func, ast.Name) else None
            if fname not in FUNCTIONS or node.keywords:
                refuse(repr(fname) if fname else f"the call {ast.unparse(node)!r}")
            fn = {"abs": sp.Abs, "min": sp.Min, "max": sp.Max}.get(fname) or getattr(sp, fname)
            return fn(*[build(a) for a in node.args])
        refuse(f"{type(node).__name__} ({ast.unparse(node)!r})")

    return build(tree)
