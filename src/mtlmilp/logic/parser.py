"""Text -> formula, with a lark LALR grammar.

Precedence, loosest first: ``->`` (right-associative), ``|``, ``&``,
``U``/``R`` (binary temporal, not associative), then the prefix operators
``!``, ``G``, ``F``.  Keywords: ``G always``, ``F eventually``, ``U until``,
``R release``, ``& && and``, ``| || or``, ``! ~ not``, ``-> => implies``,
``true``, ``false``.  A bound is ``[a,b]`` in seconds; ``[a,inf]`` (or no
bound at all) means "up to the horizon".  An atom is a region name or a linear
inequality over named outputs: ``x >= 2``, ``2*x - y <= 3``, ``x < y + 1``.  Names may be
qualified with dots (``r1.goal``, ``r1.x - r2.x >= 1``): a team's atoms are named after
their agent (:mod:`mtlmilp.team`).
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import sys
from pathlib import Path
from typing import cast

from lark import Lark, Token, Transformer, v_args
from lark import __version__ as _LARK_VERSION
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from ..errors import ParseError, SpecError
from .ast import (
    FALSE, TRUE, Always, And, Eventually, Formula, Implies, Interval, LinearPredicate, Not, Or,
    Region, Release, Until,
)

_GRAMMAR = r"""
?start: implication

?implication: disjunction
            | disjunction IMPLIES implication      -> implies

?disjunction: conjunction
            | disjunction OR conjunction           -> or_

?conjunction: binary
            | conjunction AND binary               -> and_

?binary: unary
       | unary UNTIL interval? unary               -> until
       | unary RELEASE interval? unary             -> release

?unary: primary
      | NOT unary                                  -> not_
      | ALWAYS interval? unary                     -> always
      | EVENTUALLY interval? unary                 -> eventually

?primary: "(" implication ")"
        | TRUE                                     -> true
        | FALSE                                    -> false
        | NAME                                     -> region
        | linexpr CMP linexpr                      -> comparison

linexpr: SIGN? term (SIGN term)*
term: NUMBER "*" NAME                              -> scaled
    | NAME                                         -> plain
    | NUMBER                                       -> constant

interval: "[" NUMBER "," upper "]"
upper: NUMBER | INF

ALWAYS.3: /(G|always)(?![A-Za-z0-9_.])/
EVENTUALLY.3: /(F|eventually)(?![A-Za-z0-9_.])/
UNTIL.3: /(U|until)(?![A-Za-z0-9_.])/
RELEASE.3: /(R|release)(?![A-Za-z0-9_.])/
AND.3: /&&?|and(?![A-Za-z0-9_.])/
OR.3: /\|\|?|or(?![A-Za-z0-9_.])/
NOT.3: /!|~|not(?![A-Za-z0-9_.])/
IMPLIES.3: /->|=>|implies(?![A-Za-z0-9_.])/
TRUE.3: /true(?![A-Za-z0-9_.])/
FALSE.3: /false(?![A-Za-z0-9_.])/
INF.3: /inf(?![A-Za-z0-9_.])/
CMP: "<=" | ">=" | "<" | ">"
SIGN: "+" | "-"
NAME: /[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*/
NUMBER: /(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?/

%import common.WS
%ignore WS
"""

# What each terminal is called in an error message.
_TERMINAL_TEXT = {
    "ALWAYS": "'G'", "EVENTUALLY": "'F'", "UNTIL": "'U'", "RELEASE": "'R'", "AND": "'&'",
    "OR": "'|'", "NOT": "'!'", "IMPLIES": "'->'", "TRUE": "'true'", "FALSE": "'false'",
    "INF": "'inf'", "CMP": "a comparison (<=, >=, <, >)", "SIGN": "'+' or '-'",
    "NAME": "a region or output name", "NUMBER": "a number", "LPAR": "'('", "RPAR": "')'",
    "LSQB": "'['", "RSQB": "']'", "COMMA": "','", "STAR": "'*'", "$END": "end of formula",
}


#: How the parser is built (every option that changes its tables).
_LARK_OPTIONS = {"parser": "lalr", "lexer": "contextual", "maybe_placeholders": False}


def cache_dir() -> Path:
    """Where mtlmilp keeps files it can rebuild: ``$MTLMILP_CACHE_DIR``, else ``$XDG_CACHE_HOME/mtlmilp``,
    else ``~/.cache/mtlmilp``."""
    if os.environ.get("MTLMILP_CACHE_DIR"):
        return Path(os.environ["MTLMILP_CACHE_DIR"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "mtlmilp"


def parser_cache_file() -> Path:
    """The file that holds the built LALR tables of this grammar, for this lark and this Python.

    Building the tables takes about 100 ms; loading them about 3 ms.  The name carries a hash of the
    grammar and the options, and lark checks its own hash of them (and its version) inside the file,
    so a changed grammar never loads stale tables; a missing, unreadable or corrupt file is rebuilt.
    """
    key = hashlib.sha256((_GRAMMAR + repr(sorted(_LARK_OPTIONS.items()))).encode()).hexdigest()[:16]
    python = "%d%d" % sys.version_info[:2]
    return cache_dir() / f"formula-parser-{key}-lark{_LARK_VERSION}-py{python}.lark"


def _build_parser(cache: Path | None) -> Lark:
    # the transformer runs at each LALR reduction: no recursion over the parse tree, so a long
    # chain ``a & b & c & ...`` (a left-deep tree) costs no stack
    return Lark(_GRAMMAR, **_LARK_OPTIONS, transformer=_Build(), cache=str(cache) if cache else False)


@functools.lru_cache(maxsize=1)
def _parser() -> Lark:
    try:
        cache = parser_cache_file()
        cache.parent.mkdir(parents=True, exist_ok=True)
    except (OSError, RuntimeError):  # a read-only home, or none (Path.home() raises): build the tables each time
        return _build_parser(None)
    return _build_parser(cache)


#: Chains of one connective longer than this are rebuilt as balanced trees (see :func:`_balance`).
CHAIN_BALANCE = 16

#: The largest magnitude of a number in a formula (a coefficient or a bound of a comparison), as for
#: every number of a scenario file: beyond it products in the MILP leave the solvers' range.
MAX_FORMULA_NUMBER = 1e12


def _rebuilt(node: Formula, kids: list) -> Formula:
    if isinstance(node, Not):
        return Not(kids[0])
    if isinstance(node, (And, Or, Implies)):
        return type(node)(kids[0], kids[1])
    if isinstance(node, (Always, Eventually)):
        return type(node)(kids[0], node.interval)
    if isinstance(node, (Until, Release)):
        return type(node)(kids[0], kids[1], node.interval)
    return node


def _chain(node: Formula) -> list:
    """The operands of the maximal chain of ``node``'s connective (``&`` or ``|``) under it, left to right."""
    cls, out, stack = type(node), [], [node]
    while stack:
        g = stack.pop()
        if type(g) is cls and isinstance(g, (And, Or)):  # (node is an And or an Or)
            stack += [g.right, g.left]
        else:
            out.append(g)
    return out


def _balance(formula: Formula) -> Formula:
    """The same formula with every chain of more than :data:`CHAIN_BALANCE` ``&`` (or ``|``) operands as a
    balanced tree: depth ``log2(n)`` instead of ``n``, so a flat conjunction of many atoms is no deep
    nesting.  ``min``/``max`` are associative, so the robustness is unchanged, and the witness still takes
    the leftmost operand on a tie.  Iterative (no recursion), like :func:`_depth`."""
    done: dict[int, Formula] = {}
    stack: list[tuple[Formula, bool]] = [(formula, False)]
    while stack:
        node, expanded = stack.pop()
        if id(node) in done:
            continue
        chain = _chain(node) if isinstance(node, (And, Or)) else []
        long_chain = len(chain) > CHAIN_BALANCE
        kids = chain if long_chain else list(node.children())
        if not expanded:
            stack.append((node, True))
            stack += [(k, False) for k in kids if id(k) not in done]
            continue
        new = [done[id(k)] for k in kids]
        if long_chain:
            cls = cast("type[And] | type[Or]", type(node))  # a long chain is one of And, Or
            while len(new) > 1:
                new = [cls(new[j], new[j + 1]) if j + 1 < len(new) else new[j] for j in range(0, len(new), 2)]
            done[id(node)] = new[0]
        elif all(a is b for a, b in zip(new, kids)):
            done[id(node)] = node  # nothing under it changed: the very same node
        else:
            done[id(node)] = _rebuilt(node, new)
    return done[id(formula)]


def _number(token: Token) -> float:
    value = float(str(token))
    if not math.isfinite(value):
        raise ParseError(f"line {token.line}, column {token.column}: the number {str(token)!r} is too large",
                         token.line, token.column, ())  # type: ignore[arg-type]  # the lexer's tokens have positions
    return value


#: Deepest nesting of operators a formula may have (the evaluators recurse once per level).
MAX_DEPTH = 200


def _depth(formula: Formula) -> int:
    """Nesting depth of ``formula``, without recursion."""
    deepest, stack = 0, [(formula, 1)]
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        stack.extend((child, d + 1) for child in node.children())
    return deepest


@v_args(inline=True)
class _Build(Transformer):
    def implies(self, left, _op, right):
        return Implies(left, right)

    def or_(self, left, _op, right):
        return Or(left, right)

    def and_(self, left, _op, right):
        return And(left, right)

    def not_(self, _op, operand):
        return Not(operand)

    @staticmethod
    def _split(args):
        """``(interval?, operands...)`` -> (Interval, operands)."""
        if args and isinstance(args[0], Interval):
            return args[0], args[1:]
        return Interval(), args

    def always(self, _op, *args):
        interval, (operand,) = self._split(args)
        return Always(operand, interval)

    def eventually(self, _op, *args):
        interval, (operand,) = self._split(args)
        return Eventually(operand, interval)

    def until(self, left, _op, *args):
        interval, (right,) = self._split(args)
        return Until(left, right, interval)

    def release(self, left, _op, *args):
        interval, (right,) = self._split(args)
        return Release(left, right, interval)

    def true(self, _tok):
        return TRUE

    def false(self, _tok):
        return FALSE

    def region(self, name):
        return Region(str(name))

    def interval(self, lo, hi):
        try:
            return Interval(_number(lo), hi)
        except ParseError:
            raise
        except SpecError as exc:
            raise ParseError(f"line {lo.line}, column {lo.column}: {exc}", lo.line, lo.column, ()) from None

    def upper(self, token):
        return math.inf if token.type == "INF" else _number(token)

    # Linear expressions are lists of (name or None, coefficient).
    def scaled(self, number, name):
        return (str(name), _number(number))

    def plain(self, name):
        return (str(name), 1.0)

    def constant(self, number):
        return (None, _number(number))

    def linexpr(self, *items):
        sign = 1.0
        terms = []
        for item in items:
            if isinstance(item, Token):
                sign = -1.0 if str(item) == "-" else 1.0
            else:
                name, coeff = item
                terms.append((name, sign * coeff))
                sign = 1.0
        return terms

    def comparison(self, lhs, op, rhs):
        # Move everything to the left: sum(coeff * name) + const  (op)  0.
        coeffs: dict[str, float] = {}
        const = 0.0
        for name, coeff in lhs:
            if name is None:
                const += coeff
            else:
                coeffs[name] = coeffs.get(name, 0.0) + coeff
        for name, coeff in rhs:
            if name is None:
                const -= coeff
            else:
                coeffs[name] = coeffs.get(name, 0.0) - coeff
        op_token, op = op, str(op)
        flipped = op in (">=", ">")
        sign = -1.0 if flipped else 1.0
        terms = tuple((name, sign * c) for name, c in coeffs.items() if c != 0.0)
        if not terms:
            raise ParseError(f"line {op_token.line}, column {op_token.column}: comparison '{op}' has no output in it",
                             op_token.line, op_token.column, ())
        big = [abs(c) for _, c in terms if abs(c) > MAX_FORMULA_NUMBER] + \
            ([abs(const)] if abs(const) > MAX_FORMULA_NUMBER else [])
        if big:
            raise ParseError(f"line {op_token.line}, column {op_token.column}: the number {big[0]:g} in comparison "
                             f"'{op}' is too large (at most {MAX_FORMULA_NUMBER:g} in magnitude)",
                             op_token.line, op_token.column, ())
        return LinearPredicate(terms, -sign * const, op in ("<", ">"), flipped)


def _describe(expected) -> tuple[str, ...]:
    return tuple(sorted({_TERMINAL_TEXT.get(name, repr(name)) for name in expected}))


def parse(text: str) -> Formula:
    """Parse MTL text into a :class:`~mtlmilp.logic.ast.Formula`.

    Parameters
    ----------
    text : str
        The formula (the README's "Formulas" table gives the syntax).

    Raises
    ------
    ParseError
        With ``line``, ``column`` (1-based) and what was expected there.
    """
    if not isinstance(text, str):
        raise SpecError(f"a formula must be text, got {type(text).__name__}")
    if not text.strip():
        raise ParseError("line 1, column 1: the formula is empty", 1, 1, ())
    too_deep = ParseError(f"line 1, column 1: the formula is nested too deeply (at most {MAX_DEPTH} levels)",
                          1, 1, ())
    try:
        formula = cast(Formula, _parser().parse(text))  # the transformer builds a Formula
    except UnexpectedInput as exc:
        raise _parse_error(text, exc) from None
    except RecursionError:
        raise too_deep from None
    except Exception as exc:  # lark wraps transformer errors in VisitError
        inner = getattr(exc, "orig_exc", None)
        if isinstance(inner, SpecError):
            raise inner from None
        if isinstance(inner, RecursionError):
            raise too_deep from None
        raise
    formula = _balance(formula)
    if _depth(formula) > MAX_DEPTH:
        raise too_deep
    return formula


def _parse_error(text: str, exc: UnexpectedInput) -> ParseError:
    if isinstance(exc, UnexpectedEOF):
        lines = text.splitlines() or [""]
        line, column = len(lines), len(lines[-1]) + 1
        expected = _describe(exc.expected)
        found = "the end of the formula"
    elif isinstance(exc, UnexpectedToken):
        line, column = exc.line, exc.column
        expected = _describe(exc.expected)
        found = "the end of the formula" if exc.token.type == "$END" else repr(str(exc.token))
        if exc.token.type == "$END":
            lines = text.splitlines() or [""]
            line, column = len(lines), len(lines[-1]) + 1
    elif isinstance(exc, UnexpectedCharacters):
        line, column = exc.line, exc.column
        expected = _describe(exc.allowed or ())
        pos = cast(int, exc.pos_in_stream)  # set for a character the lexer rejects
        found = repr(text[pos]) if pos < len(text) else "end"
    else:  # pragma: no cover - lark has no other kinds
        line, column, expected, found = 1, 1, (), "?"
    want = ", ".join(expected) if expected else "something else"
    return ParseError(f"line {line}, column {column}: found {found}, expected {want}", line, column, expected)
