"""Arithmetic expressions of a sweep's ``derived`` values: numbers, names,
``+ - * / ** %`` and a few math functions, evaluated without ``eval``."""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Iterable

from hyon.scenario.errors import ScenarioError, choices

MAX_EXPRESSION_CHARS = 500


def _is_number(node) -> bool:
    return isinstance(node, int | float) and not isinstance(node, bool)


FUNCTIONS: dict[str, Callable[..., float]] = {
    "sin": math.sin, "cos": math.cos, "tan": math.tan, "atan2": math.atan2,
    "radians": math.radians, "degrees": math.degrees, "sqrt": math.sqrt,
    "hypot": math.hypot, "abs": abs, "min": min, "max": max, "exp": math.exp,
    "log": math.log,
}
CONSTANTS = {"pi": math.pi}
_BINARY = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
           ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
           ast.Pow: lambda a, b: a ** b, ast.Mod: lambda a, b: a % b}


def parse_expression(text: str, where: str) -> ast.expr:
    if len(text) > MAX_EXPRESSION_CHARS:
        raise ScenarioError(f"{where}: expression longer than {MAX_EXPRESSION_CHARS} "
                            "characters")
    try:
        return ast.parse(text.strip(), mode="eval").body
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        raise ScenarioError(f"{where}: not an arithmetic expression: {text!r}") from None


def check_expression(node: ast.expr, known: Iterable[str], where: str) -> None:
    """Only numbers, known names, + - * / ** %, and the functions above."""
    known = set(known) | set(CONSTANTS)
    for sub in ast.walk(node):
        if isinstance(sub, ast.Name):
            if sub.id not in known and sub.id not in FUNCTIONS:
                raise ScenarioError(f"{where}: unknown name {sub.id!r}; valid names: "
                                    f"{choices(known)}")
        elif isinstance(sub, ast.Call):
            if not isinstance(sub.func, ast.Name) or sub.func.id not in FUNCTIONS \
                    or sub.keywords:
                raise ScenarioError(f"{where}: only these functions may be called: "
                                    f"{choices(FUNCTIONS)}")
        elif isinstance(sub, ast.Constant):
            if not _is_number(sub.value):
                raise ScenarioError(f"{where}: only numbers may appear, got {sub.value!r}")
        elif isinstance(sub, ast.BinOp):
            if type(sub.op) not in _BINARY:
                raise ScenarioError(f"{where}: operators: + - * / ** %")
        elif isinstance(sub, ast.UnaryOp):
            if not isinstance(sub.op, ast.UAdd | ast.USub):
                raise ScenarioError(f"{where}: operators: + - * / ** %")
        elif not isinstance(sub, ast.operator | ast.unaryop | ast.expr_context):
            raise ScenarioError(f"{where}: not an arithmetic expression "
                                f"({type(sub).__name__})")


def evaluate(text: float | str, names: dict[str, float | str], where: str) -> float:
    if not isinstance(text, str):
        return float(text)
    node = parse_expression(text, where)
    check_expression(node, names, where)

    def value(n: ast.expr) -> float:
        if isinstance(n, ast.Constant):
            return float(n.value)
        if isinstance(n, ast.Name):
            v = names.get(n.id, CONSTANTS.get(n.id))
            if not _is_number(v):
                raise ScenarioError(f"{where}: {n.id!r} is not a number ({v!r})")
            return float(v)
        if isinstance(n, ast.UnaryOp):
            return -value(n.operand) if isinstance(n.op, ast.USub) else value(n.operand)
        if isinstance(n, ast.BinOp):
            return float(_BINARY[type(n.op)](value(n.left), value(n.right)))
        if isinstance(n, ast.Call):
            return float(FUNCTIONS[n.func.id](*[value(a) for a in n.args]))
        raise ScenarioError(f"{where}: not an arithmetic expression")

    try:
        result = value(node)
    except ScenarioError:
        raise
    except (ArithmeticError, ValueError, TypeError, RecursionError) as e:
        raise ScenarioError(f"{where}: cannot evaluate {text!r}: {e}") from None
    if isinstance(result, complex):
        raise ScenarioError(f"{where}: {text!r} is not a real number")
    return result


