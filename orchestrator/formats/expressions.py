"""Small, safe expressions over named values: ``crane.load.z < 0.5``, ``peak_sway_deg <= 5``.

Parsed with :mod:`ast` and checked against a whitelist (numbers, names with dots,
arithmetic, comparisons, and/or/not, abs/min/max): nothing else is evaluated. Bounded at
parse time, so that no expression can hang or exhaust the evaluator: at most
``MAX_LENGTH`` characters and ``MAX_DEPTH`` levels of nesting, an exponent that is a number
of magnitude at most ``MAX_EXPONENT``; numbers are floats (no unbounded integer arithmetic)
and a power that overflows is infinite.
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

_BIN = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
        ast.Pow: operator.pow, ast.Mod: operator.mod}
_CMP = {ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge,
        ast.Eq: operator.eq, ast.NotEq: operator.ne}
_FUNCS: dict[str, Callable[..., Any]] = {"abs": abs, "min": min, "max": max, "sqrt": math.sqrt}


MAX_LENGTH = 1000
MAX_DEPTH = 50
MAX_EXPONENT = 64.0


class ExpressionError(ValueError):
    pass


def _power(base: Any, exponent: Any) -> float:
    try:
        result = float(base) ** float(exponent)
    except (OverflowError, ZeroDivisionError):
        return math.inf
    # a negative base to a fractional power has no real value
    return math.nan if isinstance(result, complex) else result


def _depth(tree: ast.AST) -> int:
    """Nesting depth of an AST, without recursion (what is being guarded against)."""
    deepest = 0
    stack = [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        deepest = max(deepest, depth)
        if deepest > MAX_DEPTH:
            break
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))
    return deepest


def _constant_exponent(node: ast.AST) -> float | None:
    sign = 1.0
    while isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        sign = -sign if isinstance(node.op, ast.USub) else sign
        node = node.operand
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return sign * float(node.value)
    return None


def _dotted(node: ast.AST) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return None if base is None else f"{base}.{node.attr}"
    return None


@dataclass(frozen=True)
class Expression:
    source: str
    names: tuple[str, ...]
    _fn: Callable[[Mapping[str, Any]], Any]

    def __call__(self, values: Mapping[str, Any]) -> Any:
        return self._fn(values)


def compile_expression(source: str) -> Expression:
    """Compile ``source``; raises :class:`ExpressionError` naming what is not allowed."""
    if len(source) > MAX_LENGTH:
        raise ExpressionError(f"the expression is {len(source)} characters long; at most {MAX_LENGTH} are allowed")
    try:
        tree = ast.parse(source.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"not a valid expression: {exc.msg}") from None
    except (RecursionError, MemoryError):
        raise ExpressionError(f"the expression is nested too deeply (at most {MAX_DEPTH} levels)") from None
    if _depth(tree) > MAX_DEPTH:
        raise ExpressionError(f"the expression is nested too deeply (at most {MAX_DEPTH} levels)")
    names: list[str] = []

    def build(node: ast.AST) -> Callable[[Mapping[str, Any]], Any]:
        dotted = _dotted(node)
        if dotted is not None:
            if dotted in ("true", "True"):
                return lambda v: True
            if dotted in ("false", "False"):
                return lambda v: False
            names.append(dotted)
            return lambda v, n=dotted: v[n]
        if isinstance(node, ast.Constant) and isinstance(node.value, bool):
            return lambda v, c=node.value: c
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
            try:
                number = float(node.value)
            except OverflowError:
                raise ExpressionError(f"the number {str(node.value)[:20]}... is beyond the floating-point range"
                                      ) from None
            return lambda v, c=number: c
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd, ast.Not)):
            inner = build(node.operand)
            if isinstance(node.op, ast.USub):
                return lambda v: -inner(v)
            if isinstance(node.op, ast.Not):
                return lambda v: not inner(v)
            return inner
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            exponent = _constant_exponent(node.right)
            if exponent is None or not abs(exponent) <= MAX_EXPONENT:
                raise ExpressionError(f"the exponent in {ast.unparse(node)[:60]!r} must be a number of magnitude at "
                                      f"most {MAX_EXPONENT:g}")
            left = build(node.left)
            return lambda v, e=exponent: _power(left(v), e)
        if isinstance(node, ast.BinOp) and type(node.op) in _BIN:
            left, right, op = build(node.left), build(node.right), _BIN[type(node.op)]
            return lambda v: op(left(v), right(v))
        if isinstance(node, ast.BoolOp):
            parts = [build(x) for x in node.values]
            if isinstance(node.op, ast.And):
                return lambda v: all(p(v) for p in parts)
            return lambda v: any(p(v) for p in parts)
        if isinstance(node, ast.Compare):
            first = build(node.left)
            rest = [(_CMP[type(op)], build(c)) for op, c in zip(node.ops, node.comparators, strict=True)
                    if type(op) in _CMP]
            if len(rest) != len(node.ops):
                raise ExpressionError("only <, <=, >, >=, ==, != comparisons are allowed")

            def compare(v: Mapping[str, Any]) -> bool:
                left = first(v)
                for op, right_fn in rest:
                    right = right_fn(v)
                    if not op(left, right):
                        return False
                    left = right
                return True

            return compare
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in _FUNCS \
                and not node.keywords:
            fn = _FUNCS[node.func.id]
            args = [build(a) for a in node.args]
            return lambda v: fn(*(a(v) for a in args))
        raise ExpressionError(f"{ast.unparse(node)!r} is not allowed (numbers, names, arithmetic, comparisons, "
                              "and/or/not, abs/min/max/sqrt)")

    fn = build(tree.body)
    return Expression(source, tuple(dict.fromkeys(names)), fn)
