"""Expressions of the bond graph kernel's law templates: their symbolic derivatives and their C form.

The law templates (:mod:`units.bondgraph.laws`) are Python expressions; this module parses
them, differentiates them by each argument (:func:`derivative`, the source of the circuits'
analytic Jacobians) and translates them into C (:func:`to_c`), for the C back end
:mod:`units.bondgraph.ccode` (docs/physics.md#bond-graph-kernel). It imports nothing of the
kernel but its errors, so laws and the C back end both build on it without a circle.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable

from units.bondgraph.errors import NoCFormError

_UNARY_MATH = {"sqrt", "exp", "log", "tanh", "sin", "cos", "fabs"}
_C_KEYWORDS = {"abs": "fabs", "fabs": "fabs", "min": "fmin", "max": "fmax"}


# ----------------------------------------------------------------------------- expressions
def _parse(expr: str, where: str) -> ast.expr:
    try:
        return ast.parse(expr, mode="eval").body
    except SyntaxError as exc:
        raise NoCFormError(f"{where}: the expression {expr!r} is not valid Python ({exc.msg})") from None


def _num(v: float) -> ast.Constant:
    return ast.Constant(float(v))


def _is_num(node: ast.expr | None, value: float) -> bool:
    return isinstance(node, ast.Constant) and isinstance(node.value, int | float) and float(node.value) == value


def _add(a: ast.expr | None, b: ast.expr | None) -> ast.expr | None:
    if a is None:
        return b
    if b is None:
        return a
    return ast.BinOp(a, ast.Add(), b)


def _sub(a: ast.expr | None, b: ast.expr | None) -> ast.expr | None:
    if b is None:
        return a
    if a is None:
        return ast.UnaryOp(ast.USub(), b)
    return ast.BinOp(a, ast.Sub(), b)


def _mul(a: ast.expr | None, b: ast.expr | None) -> ast.expr | None:
    if a is None or b is None:
        return None
    if _is_num(a, 1.0):
        return b
    if _is_num(b, 1.0):
        return a
    return ast.BinOp(a, ast.Mult(), b)


def _div(a: ast.expr | None, b: ast.expr) -> ast.expr | None:
    if a is None:
        return None
    return ast.BinOp(a, ast.Div(), b)


def _call(name: str, *args: ast.expr) -> ast.Call:
    return ast.Call(ast.Name(name), list(args), [])


def _d(node: ast.expr, var: str, where: str) -> ast.expr | None:
    """Symbolic derivative of ``node`` with respect to the name ``var``; None stands for zero."""
    if isinstance(node, ast.Constant):
        return None
    if isinstance(node, ast.Name):
        return _num(1.0) if node.id == var else None
    if isinstance(node, ast.UnaryOp):
        if isinstance(node.op, ast.USub):
            d = _d(node.operand, var, where)
            return None if d is None else ast.UnaryOp(ast.USub(), d)
        if isinstance(node.op, ast.UAdd):
            return _d(node.operand, var, where)
    if isinstance(node, ast.BinOp):
        a, b = node.left, node.right
        da, db = _d(a, var, where), _d(b, var, where)
        if isinstance(node.op, ast.Add):
            return _add(da, db)
        if isinstance(node.op, ast.Sub):
            return _sub(da, db)
        if isinstance(node.op, ast.Mult):
            return _add(_mul(da, b), _mul(a, db))
        if isinstance(node.op, ast.Div):
            return _sub(_div(da, b), _div(_mul(a, db), ast.BinOp(b, ast.Mult(), b)))
        if isinstance(node.op, ast.Pow):
            if db is None:  # a ** c: c a^(c-1) da
                return _mul(_mul(b, ast.BinOp(a, ast.Pow(), ast.BinOp(b, ast.Sub(), _num(1.0)))), da)
            # a ** b = exp(b log a)
            return _mul(node, _add(_mul(db, _call("log", a)), _div(_mul(b, da), a)))
    if isinstance(node, ast.IfExp):
        da, db = _d(node.body, var, where), _d(node.orelse, var, where)
        if da is None and db is None:
            return None
        return ast.IfExp(node.test, da or _num(0.0), db or _num(0.0))
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and not node.keywords:
        fn, args = node.func.id, node.args
        if fn in _UNARY_MATH | {"abs"} and len(args) == 1:
            (a,) = args
            da = _d(a, var, where)
            if da is None:
                return None
            outer = {
                "sqrt": lambda: ast.BinOp(_num(0.5), ast.Div(), node),
                "exp": lambda: node,
                "log": lambda: ast.BinOp(_num(1.0), ast.Div(), a),
                "tanh": lambda: ast.BinOp(_num(1.0), ast.Sub(), ast.BinOp(node, ast.Mult(), node)),
                "sin": lambda: _call("cos", a),
                "cos": lambda: ast.UnaryOp(ast.USub(), _call("sin", a)),
                "fabs": lambda: _call("copysign", _num(1.0), a),
                "abs": lambda: _call("copysign", _num(1.0), a),
            }[fn]()
            return _mul(outer, da)
        if fn == "copysign" and len(args) == 2:
            da = _d(args[0], var, where)
            sign = ast.BinOp(_call("copysign", _num(1.0), args[0]), ast.Mult(), _call("copysign", _num(1.0), args[1]))
            return _mul(sign, da)
        if fn in ("min", "max") and len(args) >= 2:
            a = args[0]
            b = args[1] if len(args) == 2 else ast.Call(ast.Name(fn), list(args[1:]), [])
            da, db = _d(a, var, where), _d(b, var, where)
            if da is None and db is None:
                return None
            op = ast.LtE() if fn == "min" else ast.GtE()
            return ast.IfExp(ast.Compare(a, [op], [b]), da or _num(0.0), db or _num(0.0))
    if _free_names(node).isdisjoint({var}):
        return None  # a condition or a construct that does not depend on var
    raise NoCFormError(f"{where}: cannot differentiate {ast.unparse(node)!r} with respect to {var}")


def _free_names(node: ast.expr) -> set[str]:
    names = set()
    for n in ast.walk(node):
        if isinstance(n, ast.Name):
            names.add(n.id)
    for n in ast.walk(node):
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name):
            names.discard(n.func.id)
    return names


def derivative(template: str, index: int, n_args: int) -> str:
    """The derivative of a law template (module docstring of :mod:`laws`) by its argument ``index``.

    Returned as a template of the same kind (Python, placeholders ``{0}``..), ``"0.0"`` where
    the law does not depend on that argument.
    """
    names = [f"_a{i}" for i in range(n_args)]
    expr = _parse(template.format(*names), f"template {template!r}")
    d = _d(expr, names[index], f"template {template!r}")
    if d is None:
        return "0.0"
    text = ast.unparse(d)
    for i, nm in enumerate(names):
        text = text.replace(nm, f"{{{i}}}")
    return text


_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_CMPOPS = {ast.Gt: ">", ast.Lt: "<", ast.GtE: ">=", ast.LtE: "<=", ast.Eq: "==", ast.NotEq: "!="}


def _c_literal(v: float) -> str:
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    text = repr(float(v))
    return f"({text})" if text.startswith("-") else text


def to_c(node: ast.expr, name: Callable[[str], str], where: str) -> str:
    """C text of a Python expression; ``name`` maps each variable to its C identifier."""
    def c(n: ast.expr) -> str:
        if isinstance(n, ast.Constant):
            if isinstance(n.value, bool):
                return "1.0" if n.value else "0.0"
            if isinstance(n.value, int | float):
                return _c_literal(float(n.value))
        elif isinstance(n, ast.Name):
            if n.id == "pi":
                return _c_literal(math.pi)
            return name(n.id)
        elif isinstance(n, ast.UnaryOp):
            if isinstance(n.op, ast.USub):
                return f"(-{c(n.operand)})"
            if isinstance(n.op, ast.UAdd):
                return c(n.operand)
            if isinstance(n.op, ast.Not):
                return f"(!{c(n.operand)})"
        elif isinstance(n, ast.BinOp):
            if type(n.op) in _BINOPS:
                return f"({c(n.left)} {_BINOPS[type(n.op)]} {c(n.right)})"
            if isinstance(n.op, ast.Pow):
                return f"pow({c(n.left)}, {c(n.right)})"
        elif isinstance(n, ast.Compare):
            parts = []
            left = n.left
            for op, right in zip(n.ops, n.comparators, strict=True):
                if type(op) not in _CMPOPS:
                    break
                parts.append(f"({c(left)} {_CMPOPS[type(op)]} {c(right)})")
                left = right
            else:
                return "(" + " && ".join(parts) + ")"
        elif isinstance(n, ast.BoolOp):
            op = " && " if isinstance(n.op, ast.And) else " || "
            return "(" + op.join(c(v) for v in n.values) + ")"
        elif isinstance(n, ast.IfExp):
            return f"({c(n.test)} ? {c(n.body)} : {c(n.orelse)})"
        elif isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and not n.keywords:
            fn, args = n.func.id, n.args
            if fn in _UNARY_MATH and len(args) == 1:
                return f"{fn}({c(args[0])})"
            if fn == "abs" and len(args) == 1:
                return f"fabs({c(args[0])})"
            if fn == "copysign" and len(args) == 2:
                return f"copysign({c(args[0])}, {c(args[1])})"
            if fn in ("min", "max") and len(args) >= 2:
                out = c(args[-1])
                for a in reversed(args[:-1]):
                    out = f"{_C_KEYWORDS[fn]}({c(a)}, {out})"
                return out
        raise NoCFormError(f"{where}: {ast.unparse(n)!r} has no C form (templates may use arithmetic, "
                           "comparisons, a if c else b, sqrt, exp, log, tanh, sin, cos, fabs, abs, "
                           "copysign, min, max)")
    return c(node)
