"""The safe expression parser: the whitelist grammar, and rejection of everything else with
an error that names the key path and quotes the offending text. Nothing is ever eval'ed."""
from __future__ import annotations

import builtins
import math

import casadi as ca
import pytest

from workbench.errors import ConfigError, ExpressionError
from workbench.models.expressions import parse_expression

X = ca.SX.sym("x")
Y = ca.SX.sym("y")
SYMS = {"x": X, "y": Y, "m": 2.0, "k": 40.0}


def value(text, x=0.7, y=-1.3):
    """Parse ``text`` over x, y (symbols) and m = 2, k = 40 (numbers) and evaluate it."""
    e = parse_expression(text, SYMS, "p")
    return float(ca.Function("f", [X, Y], [ca.SX(e)])(x, y))


@pytest.mark.parametrize("text, want", [
    ("1 + 2*3", 7.0),
    ("2^3", 8.0),
    ("2**3", 8.0),
    ("2^3^2", 2.0 ** 9),                 # right-associative, as in maths
    ("-x^2", -(0.7 ** 2)),               # unary minus binds looser than power
    ("(-x)^2", 0.7 ** 2),
    ("x^-1", 1 / 0.7),
    ("-x - -y", -0.7 - 1.3),
    ("+x", 0.7),
    ("0.5*m*x^2 + k*y", 0.5 * 2 * 0.49 + 40 * -1.3),
    ("x/y/2", 0.7 / -1.3 / 2),
    ("sin(x) + cos(y) - tan(x)", math.sin(0.7) + math.cos(-1.3) - math.tan(0.7)),
    ("exp(x) * log(m) + sqrt(k) + abs(y)", math.exp(0.7) * math.log(2) + math.sqrt(40) + 1.3),
    ("sin(x + y)^2 + cos(x+y)^2", 1.0),
    ("1e-3*x + 2.5E2", 1e-3 * 0.7 + 250.0),
    ("  x + 1  ", 1.7),
    ("x +\n  y\n", 0.7 - 1.3),           # a YAML block scalar keeps its line breaks
    ("\tx*\ty", 0.7 * -1.3),
])
def test_valid_expressions(text, want):
    assert value(text) == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_numbers_and_symbols_only():
    assert parse_expression("3", {}) == 3.0
    assert parse_expression(2.5, {}) == 2.5          # YAML may hand over a number
    assert parse_expression("m*k", SYMS) == 80.0     # numeric params fold to a number
    e = parse_expression("x*y", SYMS)
    assert isinstance(e, ca.SX) and ca.depends_on(e, X) and ca.depends_on(e, Y)


@pytest.mark.parametrize("text, quoted", [
    ("__import__('os')", "__import__('os')"),
    ("__import__('os').system('true')", "__import__('os').system('true')"),
    ("x.real", "x.real"),
    ("(lambda: 1)()", "(lambda: 1)()"),
    ("lambda x: x", "lambda x: x"),
    ("z + 1", "z"),
    ("2*foo(x)", "foo(x)"),
    ("eval('1')", "eval('1')"),
    ("open('f')", "open('f')"),
    ("x[0]", "x[0]"),
    ("'abc'", "'abc'"),
    ("x + 'a'", "'a'"),
    ("x < 1", "x < 1"),
    ("x^2 == y", "x^2 == y"),            # quoted as written, with '^'
    ("x if y else 1", "x if y else 1"),
    ("x and y", "x and y"),
    ("not x", "not x"),
    ("~x", "~x"),
    ("x % 2", "x % 2"),
    ("x // 2", "x // 2"),
    ("x @ y", "x @ y"),
    ("[x, y]", "[x, y]"),
    ("{x: 1}", "{x: 1}"),
    ("True", "True"),
    ("None", "None"),
    ("1j", "1j"),
    ("sin", "sin"),
    ("sin(x, y)", "sin(x, y)"),
    ("sin(x=1)", "sin(x=1)"),
    ("sin(*x)", "sin(*x)"),
    ("(y := 1)", "y := 1"),
    ("f'{x}'", "f'{x}'"),
    ("  q + 1", "q"),                    # leading blanks do not shift the quote
    ("x +\n  bogus", "bogus"),
    ("1/0", "1/0"),
    ("10^400", "10^400"),
    ("(-8)^0.5", "(-8)^0.5"),
])
def test_rejected_with_the_offending_text_quoted(text, quoted):
    with pytest.raises(ExpressionError) as err:
        parse_expression(text, SYMS, "model.lagrangian.kinetic")
    msg = str(err.value)
    assert msg.startswith("model.lagrangian.kinetic: ")
    assert repr(quoted) in msg
    assert err.value.path == "model.lagrangian.kinetic"
    assert isinstance(err.value, ConfigError) and isinstance(err.value, ValueError)


@pytest.mark.parametrize("text, pattern", [
    ("x +", "cannot parse expression 'x \\+'"),
    ("x ^^ 2", "cannot parse"),
    ("", "empty expression"),
    ("   ", "empty expression"),
    ("x # a comment hides the rest", "'#' is not allowed"),
    ("x;y", "cannot parse"),
    ("import os", "cannot parse"),
    ("x" * 10_001, "longer than 10000 characters"),
    ("+".join(["x"] * 5000), "nested too deeply"),
    ("(" * 500 + "x" + ")" * 500, "cannot parse|nested too deeply"),
])
def test_malformed(text, pattern):
    with pytest.raises(ExpressionError, match=pattern):
        parse_expression(text, SYMS, "p")


@pytest.mark.parametrize("bad", [None, True, ["x"], {"x": 1}])
def test_not_a_string(bad):
    with pytest.raises(ExpressionError, match="p: expected an expression string"):
        parse_expression(bad, SYMS, "p")


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(ExpressionError, match=r"unknown name 'dy' \(known: k, m, x, y\)"):
        parse_expression("0.5*m*dy^2", SYMS, "p")


def test_never_evaluates(tmp_path, monkeypatch):
    """Malicious text has no side effect, and neither eval nor exec is used (ast.parse
    compiles to a syntax tree only, through the builtin compile, so that one stays)."""
    target = tmp_path / "pwned"
    attacks = [
        f"__import__('os').system('touch {target}')",
        f"open('{target}', 'w').write('x')",
        f"(lambda: __import__('pathlib').Path('{target}').touch())()",
        f"[c for c in ().__class__.__base__.__subclasses__()]",
        f"exec(\"open('{target}', 'w')\")",
    ]

    def trap(*a, **k):
        raise AssertionError("eval/exec must not be called")

    monkeypatch.setattr(builtins, "eval", trap)
    monkeypatch.setattr(builtins, "exec", trap)
    for text in attacks:
        with pytest.raises(ExpressionError):
            parse_expression(text, SYMS, "p")
    # and valid text still works with the traps set
    assert value("sin(x)^2 + cos(x)^2") == pytest.approx(1.0)
    assert not target.exists()


def test_custom_tables_for_sympy():
    sp = pytest.importorskip("sympy")
    a = sp.Symbol("a")
    e = parse_expression("sin(a)^2 + 1/2", {"a": a}, functions={"sin": sp.sin},
                         number=lambda v: sp.nsimplify(v, rational=True))
    assert sp.simplify(e - (sp.sin(a) ** 2 + sp.Rational(1, 2))) == 0
    with pytest.raises(ExpressionError, match="'cos\\(a\\)'"):
        parse_expression("cos(a)", {"a": a}, functions={"sin": sp.sin})
