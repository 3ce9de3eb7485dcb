"""Formula -> text, in the grammar of :mod:`mtlmilp.logic.parser`, so that ``parse(str(f)) == f``."""

from __future__ import annotations

from .ast import (
    Always, And, Constant, Eventually, Formula, Implies, Interval, LinearPredicate, Not, Or, Region,
    Release, Until, _num,
)

# Binding strength, loosest first; the parser uses the same order.
_PRECEDENCE = {Implies: 1, Or: 2, And: 3, Until: 4, Release: 4, Not: 5, Always: 5, Eventually: 5}
_ATOM_PRECEDENCE = 6


def _precedence(node: Formula) -> int:
    return _PRECEDENCE.get(type(node), _ATOM_PRECEDENCE)


def _interval(interval: Interval) -> str:
    return "" if interval == Interval() else str(interval)


def _linear(node: LinearPredicate) -> str:
    sign = -1.0 if node.flipped else 1.0
    parts: list[str] = []
    for name, coeff in node.terms:
        coeff *= sign
        mag = abs(coeff)
        body = name if mag == 1.0 else f"{_num(mag)}*{name}"
        if not parts:
            parts.append(body if coeff >= 0 else f"-{body}")
        else:
            parts.append(("+ " if coeff >= 0 else "- ") + body)
    op = ("<" if node.strict else "<=") if not node.flipped else (">" if node.strict else ">=")
    lhs = " ".join(parts) if parts else "0"
    return f"{lhs} {op} {_num(node.bound * sign)}"


def to_text(node: Formula) -> str:
    """The formula as text that parses back to an equal formula."""
    if isinstance(node, Constant):
        return "true" if node.value else "false"
    if isinstance(node, Region):
        return node.name
    if isinstance(node, LinearPredicate):
        return _linear(node)
    prec = _precedence(node)

    def wrap(child: Formula, tight: bool) -> str:
        text = to_text(child)
        cprec = _precedence(child)
        return f"({text})" if (cprec < prec or (tight and cprec == prec)) else text

    if isinstance(node, Not):
        return "!" + wrap(node.operand, False)
    if isinstance(node, Always):
        return f"G{_interval(node.interval)} " + wrap(node.operand, False)
    if isinstance(node, Eventually):
        return f"F{_interval(node.interval)} " + wrap(node.operand, False)
    if isinstance(node, And):  # left-associative
        return f"{wrap(node.left, False)} & {wrap(node.right, True)}"
    if isinstance(node, Or):
        return f"{wrap(node.left, False)} | {wrap(node.right, True)}"
    if isinstance(node, Implies):  # right-associative
        return f"{wrap(node.left, True)} -> {wrap(node.right, False)}"
    if isinstance(node, Until):  # not associative: parenthesise both sides at equal strength
        return f"{wrap(node.left, True)} U{_interval(node.interval)} {wrap(node.right, True)}"
    if isinstance(node, Release):
        return f"{wrap(node.left, True)} R{_interval(node.interval)} {wrap(node.right, True)}"
    raise TypeError(f"no printer for formula node {type(node).__name__}")
