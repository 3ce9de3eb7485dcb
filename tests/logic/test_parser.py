"""Grammar, printer and formula transformations (issue 2)."""

from __future__ import annotations

import functools
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mtlmilp import ParseError, SpecError, parse, robustness
from mtlmilp.logic import (
    FALSE, TRUE, Always, And, Eventually, Formula, Implies, Interval, LinearPredicate, Not, Or, Region, Release,
    Until, horizon, horizon_steps, is_nnf, nnf, polarity,
)
from mtlmilp.logic.printer import to_text

from strategies import formulas

a, b, c = Region("a"), Region("b"), Region("c")


# --- round trip -------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(formulas(max_leaves=10))
def test_print_then_parse_is_identity(f):
    assert parse(str(f)) == f


@settings(max_examples=100, deadline=None)
@given(formulas(max_leaves=10))
def test_printing_is_stable(f):
    text = str(f)
    assert str(parse(text)) == text


# Keywords: replace each symbol of the printed text by its word and the tree must not change.
_WORDS = [
    (r"\bG(?=[\[ ])", "always"), (r"\bF(?=[\[ ])", "eventually"), (r"\bU(?=[\[ ])", "until"),
    (r"\bR(?=[\[ ])", "release"), (r" & ", " and "), (r" \| ", " or "), (r"!", "not "),
    (r" -> ", " implies "),
]


@settings(max_examples=150, deadline=None)
@given(formulas(max_leaves=8))
def test_keywords_parse_like_symbols(f):
    text = str(f)
    worded = text
    for pattern, word in _WORDS:
        worded = re.sub(pattern, word, worded)
    assert parse(worded) == f


@pytest.mark.parametrize(
    "symbols, words",
    [
        ("G[0,1] a", "always[0,1] a"),
        ("F a", "eventually a"),
        ("a U[0,2] b", "a until[0,2] b"),
        ("a R b", "a release b"),
        ("a & b", "a and b"),
        ("a & b", "a && b"),
        ("a | b", "a or b"),
        ("a | b", "a || b"),
        ("!a", "not a"),
        ("!a", "~a"),
        ("a -> b", "a implies b"),
        ("a -> b", "a => b"),
        ("G[0,1] (a & !b)", "always [0, 1] (a and not b)"),
    ],
)
def test_keyword_spellings(symbols, words):
    assert parse(words) == parse(symbols)


def test_names_that_start_with_keywords_are_regions():
    assert parse("Goal & Free") == And(Region("Goal"), Region("Free"))
    assert parse("android | order") == Or(Region("android"), Region("order"))
    assert parse("F nothing") == Eventually(Region("nothing"))
    assert parse("until_x U unsafe") == Until(Region("until_x"), Region("unsafe"))


# --- precedence, by hand -------------------------------------------------------------


@pytest.mark.parametrize(
    "text, tree",
    [
        ("a & b | c", Or(And(a, b), c)),
        ("a | b & c", Or(a, And(b, c))),
        ("a | b -> c", Implies(Or(a, b), c)),
        ("a -> b -> c", Implies(a, Implies(b, c))),  # right-associative
        ("a & b & c", And(And(a, b), c)),  # left-associative
        ("a | b | c", Or(Or(a, b), c)),
        ("!a & b", And(Not(a), b)),
        ("!(a & b)", Not(And(a, b))),
        ("!a U b", Until(Not(a), b)),  # prefix operators bind tighter than U
        ("G a U b", Until(Always(a), b)),
        ("a U b & c", And(Until(a, b), c)),  # U binds tighter than &
        ("a & b U c", And(a, Until(b, c))),
        ("a R[0,1] b | c", Or(Release(a, b, Interval(0, 1)), c)),
        ("G F a", Always(Eventually(a))),
        ("G[0,2] F[1,1.5] a", Always(Eventually(a, Interval(1, 1.5)), Interval(0, 2))),
        ("!!a", Not(Not(a))),
        ("G (a -> F[0,3] b)", Always(Implies(a, Eventually(b, Interval(0, 3))))),
        ("true & false", And(TRUE, FALSE)),
        ("F[2,inf] a", Eventually(a, Interval(2, math.inf))),
        ("x >= 2", LinearPredicate((("x", -1.0),), -2.0, False, True)),
        ("2*x - y <= 3", LinearPredicate((("x", 2.0), ("y", -1.0)), 3.0)),
        ("x < y + 1", LinearPredicate((("x", 1.0), ("y", -1.0)), 1.0, True)),
        ("-x + 0.5*y > -1", LinearPredicate((("x", 1.0), ("y", -0.5)), 1.0, True, True)),
        ("x + x <= 4", LinearPredicate((("x", 2.0),), 4.0)),
        ("!x <= 1 & y > 0", And(Not(LinearPredicate((("x", 1.0),), 1.0)), LinearPredicate((("y", -1.0),), 0.0, True))),
    ],
)
def test_precedence(text, tree):
    assert parse(text) == tree


def test_ge_is_stored_as_negated_le():
    ge = parse("x >= 2")
    assert ge == parse("-x <= -2")  # same tree, it only prints differently
    assert str(ge) == "x >= 2"
    assert ge.negated() == LinearPredicate((("x", 1.0),), 2.0, True)  # x < 2


# --- parse errors ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, line, column, message",
    [
        ("a &", 1, 4, r"line 1, column 4: found the end of the formula"),
        ("(a", 1, 3, r"line 1, column 3: .*expected '\)'"),
        ("a b", 1, 3, r"line 1, column 3: found 'b'"),
        ("G[0,1 a", 1, 7, r"line 1, column 7: found 'a', expected .*'\]'"),
        ("a U b U c", 1, 7, r"line 1, column 7: found 'U'"),  # U is not associative
        ("a & $", 1, 5, r"line 1, column 5: found '\$'"),
        ("a &\n  & b", 2, 3, r"line 2, column 3: found '&'"),
        ("G[0,1] (a\n  | b\n  & )", 3, 5, r"line 3, column 5: found '\)'"),
        ("a\n & (b |", 2, 8, r"line 2, column 8: found the end of the formula"),
        ("x <= ", 1, 6, r"line 1, column 6"),
        ("F[0,] a", 1, 5, r"line 1, column 5: found '\]'"),
        ("   ", 1, 1, r"line 1, column 1: the formula is empty"),
    ],
)
def test_parse_errors_have_line_and_column(text, line, column, message):
    with pytest.raises(ParseError, match=message) as info:
        parse(text)
    assert (info.value.line, info.value.column) == (line, column)
    assert isinstance(info.value, SpecError) and isinstance(info.value, ValueError)


def test_parse_error_lists_what_was_expected():
    with pytest.raises(ParseError) as info:
        parse("a &")
    assert "'('" in info.value.expected and "'!'" in info.value.expected


def test_half_open_interval_is_rejected():
    # Bounds are closed; ``[0,5)`` used to parse silently as ``[0,5]``.
    with pytest.raises(ParseError, match=r"line 1, column 6: found '\)'"):
        parse("G[0,5) a")


def test_comparison_without_outputs_is_an_error():
    with pytest.raises(SpecError, match="comparison '<=' has no output"):
        parse("3 <= 4")
    with pytest.raises(SpecError, match="no output"):
        parse("x - x <= 1")


def test_parse_rejects_non_text():
    with pytest.raises(SpecError, match="must be text, got int"):
        parse(3)


# --- bounds -----------------------------------------------------------------------------


def test_interval_upper_below_lower():
    with pytest.raises(SpecError, match=r"line 1, column 3: interval \[2.0, 1.0\] has its upper bound below"):
        parse("G[2,1] a")
    with pytest.raises(SpecError, match="upper bound below its lower bound"):
        Interval(3.0, 2.5)
    with pytest.raises(SpecError, match="lower bound -1.0 must be a finite number >= 0"):
        Interval(-1.0, 2.0)


def test_bound_not_a_multiple_of_dt_is_named():
    f = parse("G[0,2] (a & F[0,0.3] b)")
    with pytest.raises(SpecError, match=r"bound of 'F\[0,0.3\] b' 0.3 s is not a multiple of dt = 0.2 s"):
        horizon_steps(f, 0.2)
    with pytest.raises(SpecError, match=r"0.75 s is not a multiple of dt = 0.5 s"):
        robustness("x <= 1 U[0.75,1] x >= 0", np.zeros((5, 1)), dt=0.5)
    with pytest.raises(SpecError, match="dt must be a positive number"):
        horizon_steps(f, 0.0)
    # A multiple up to rounding is fine: 0.3 = 3 * 0.1 in floating point.
    assert horizon_steps(parse("F[0,0.3] a"), 0.1) == 3


# --- horizon ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, seconds",
    [
        ("a", 0.0),
        ("!x <= 1", 0.0),
        ("G[0,3] a", 3.0),
        ("F[1,2] a", 2.0),
        ("G[0,3] F[1,2] a", 5.0),  # nested: sum of upper bounds
        ("G[0,3] F[1,2] a & F[0,6] b", 6.0),  # max over branches
        ("G[0,3] F[1,2] a | F[0,4] b", 5.0),
        ("a U[0,2] F[0,1.5] b", 3.5),  # U: hi + max(left, right)
        ("G[0,1] a R[1,2] b", 3.0),
        ("(G[0,1] a) -> F[0,2] G[0,0.5] b", 2.5),
        ("!G[0,4] a", 4.0),
        ("G[0,1] (F[0,1] (G[0,1] a) | b)", 3.0),
        ("F a", math.inf),
        ("G[0,1] (a U b)", math.inf),
    ],
)
def test_horizon(text, seconds):
    assert horizon(parse(text)) == seconds


def test_horizon_steps():
    assert horizon_steps(parse("G[0,3] F[1,2] a"), 0.5) == 10
    assert horizon_steps(parse("a"), 0.1) == 0
    assert horizon_steps(parse("F[0,inf] a"), 0.5) is None


@settings(max_examples=100, deadline=None)
@given(formulas(max_leaves=8))
def test_horizon_is_unchanged_by_nnf(f):
    assert horizon(nnf(f)) == horizon(f)


# --- polarity -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, safe, unsafe",
    [
        ("a", {"a"}, set()),
        ("!a", set(), {"a"}),
        ("F goal & G !obs", {"goal"}, {"obs"}),
        ("!(a | !b)", {"b"}, {"a"}),
        ("a -> b", {"b"}, {"a"}),  # the antecedent is negated
        ("!(a -> b)", {"a"}, {"b"}),
        ("!G[0,1] (a U !b)", {"b"}, {"a"}),  # !(a U !b) = !a R b
        ("a & !a", {"a"}, {"a"}),  # both
        ("x <= 1 & !(x >= 2)", set(), set()),  # linear atoms are not regions
        ("!!c", {"c"}, set()),
        ("(a R b) -> c", {"c"}, {"a", "b"}),
    ],
)
def test_polarity(text, safe, unsafe):
    assert polarity(parse(text)) == (frozenset(safe), frozenset(unsafe))


# --- negation normal form -------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(formulas(max_leaves=10))
def test_nnf_leaves_negations_only_on_regions(f):
    g = nnf(f)
    assert is_nnf(g)
    for node in g.walk():
        assert not isinstance(node, Implies)
        if isinstance(node, Not):
            assert isinstance(node.operand, Region)
    assert nnf(g) == g  # idempotent


def test_nnf_by_hand():
    assert nnf(parse("!G[0,1] a")) == Eventually(Not(a), Interval(0, 1))
    assert nnf(parse("!(a U[0,2] b)")) == Release(Not(a), Not(b), Interval(0, 2))
    assert nnf(parse("!(a R b)")) == Until(Not(a), Not(b))
    assert nnf(parse("a -> b")) == Or(Not(a), b)
    assert nnf(parse("!(a -> b)")) == And(a, Not(b))
    assert nnf(parse("!x <= 1")) == LinearPredicate((("x", 1.0),), 1.0).negated()
    assert nnf(parse("!x <= 1")) == parse("x > 1")
    assert nnf(parse("!true")) == FALSE
    assert is_nnf(parse("!a & F !b"))
    assert not is_nnf(parse("!!a"))
    assert not is_nnf(parse("!(x <= 1)"))
    assert not is_nnf(parse("a -> b"))


def test_operations_reject_unknown_nodes():
    odd = Formula()  # a node type with no case anywhere
    for operation in (to_text, nnf, horizon):
        with pytest.raises(TypeError, match="no (printer|case) for formula node Formula"):
            operation(And(a, odd))


# --- the cached LALR tables ------------------------------------------------------------------------

_BAD_TEXTS = ["a &", "(a", "a b", "G[0,1 a", "a U b U c", "a & $", "F[0,] a", "x <= ", "G[0,1] (a\n  | b\n  & )"]


@pytest.fixture()
def parser_cache(tmp_path, monkeypatch):
    from mtlmilp.logic import parser as parser_module

    monkeypatch.setenv("MTLMILP_CACHE_DIR", str(tmp_path))
    parser_module._parser.cache_clear()
    yield parser_module, parser_module.parser_cache_file()
    parser_module._parser.cache_clear()


def _outcome(lark_parser, text):
    try:
        return "tree", lark_parser.parse(text)
    except Exception as exc:  # noqa: BLE001 - the error kind and where it points is what is compared
        return "error", type(exc).__name__, getattr(exc, "line", None), getattr(exc, "column", None), \
            sorted(getattr(exc, "expected", None) or getattr(exc, "allowed", None) or ())


@functools.lru_cache(maxsize=1)
def _cached_and_fresh_tables():
    """Raw parsers (no transformer): one whose tables were written to a cache file and read back, one built
    from the grammar text."""
    import tempfile

    from lark import Lark

    from mtlmilp.logic import parser as parser_module

    path = f"{tempfile.mkdtemp()}/tables.lark"
    Lark(parser_module._GRAMMAR, **parser_module._LARK_OPTIONS, cache=path)  # writes the file
    cached = Lark(parser_module._GRAMMAR, **parser_module._LARK_OPTIONS, cache=path)  # reads it
    fresh = Lark(parser_module._GRAMMAR, **parser_module._LARK_OPTIONS)
    return path, cached, fresh, parser_module._build_parser(parser_module.Path(path)), parser_module._build_parser(None)


@settings(max_examples=150, deadline=None)
@given(formulas(max_leaves=10))
def test_tables_loaded_from_the_cache_parse_like_the_grammar(f):
    """The tables read back from the cache file give the same raw parse trees and the same errors as tables
    built from the grammar text, and the same formulas through the transformer."""
    _, cached, fresh, cached_built, fresh_built = _cached_and_fresh_tables()
    for text in [str(f), *_BAD_TEXTS]:
        assert _outcome(cached, text) == _outcome(fresh, text)
    assert cached_built.parse(str(f)) == fresh_built.parse(str(f)) == f


def test_parse_writes_the_cache_once_and_reads_it_back(parser_cache):
    parser_module, cache = parser_cache
    assert not cache.exists()
    assert parse("G[0,2] (a | F b)") == Always(Or(a, Eventually(b)), Interval(0, 2))
    assert cache.exists() and cache.stat().st_size > 0
    stamp = cache.stat().st_mtime_ns
    parser_module._parser.cache_clear()
    assert parse("a U[0,1] b") == Until(a, b, Interval(0, 1))
    assert cache.stat().st_mtime_ns == stamp  # read, not rewritten
    with pytest.raises(ParseError, match=r"line 1, column 4: found the end of the formula"):
        parse("a &")


def test_a_corrupt_cache_is_rebuilt(parser_cache):
    parser_module, cache = parser_cache
    cache.write_bytes(b"not the tables\n\x00\x01")
    assert parse("G a") == Always(a)
    parser_module._parser.cache_clear()
    assert parse("F b & c") == And(Eventually(b), c)
    assert cache.read_bytes()[:14] != b"not the tables"


def test_the_cache_file_changes_with_the_grammar(parser_cache, monkeypatch):
    parser_module, cache = parser_cache
    monkeypatch.setattr(parser_module, "_GRAMMAR", parser_module._GRAMMAR + "\n// changed\n")
    assert parser_module.parser_cache_file() != cache


def test_an_unwritable_cache_dir_still_parses(tmp_path, monkeypatch):
    from mtlmilp.logic import parser as parser_module

    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("MTLMILP_CACHE_DIR", str(blocker / "sub"))  # its parent is a file: mkdir fails
    parser_module._parser.cache_clear()
    try:
        assert parse("G a") == Always(a)
    finally:
        parser_module._parser.cache_clear()


def test_no_home_directory_still_parses(monkeypatch):
    from mtlmilp.logic import parser as parser_module

    def no_home(cls):
        raise RuntimeError("Could not determine home directory.")

    monkeypatch.delenv("MTLMILP_CACHE_DIR", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setattr(parser_module.Path, "home", classmethod(no_home))
    parser_module._parser.cache_clear()
    try:
        assert parse("F[0,1] a") == Eventually(a, Interval(0, 1))
    finally:
        parser_module._parser.cache_clear()
