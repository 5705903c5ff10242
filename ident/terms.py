"""User terms: `term:CHANNEL:EXPRESSION[; NAME=START[LOW,HIGH]; …]` parsed, checked, compiled.

A term is physics the vocabulary lacks, written by the user (or proposed by discovery.py) as a
formula in the crane's variables; every other identifier in it is a parameter fitted like an
effect's. The formula is read with Python's own parser into a syntax tree that is checked node
by node (numbers, names, + − * / **, calls of whitelisted functions; no attribute access, no
subscripts, no keywords, no dunder names) and only then built into a sympy expression from
those nodes: no string is ever evaluated. The sympy expression is compiled to a postfix program
for the kernel's stack machine (sim/terms_kernel.py), so a new formula costs no numba
compilation; the term is an `Effect` whose `apply` writes that program, with the parameter
values in it, into the kernel's parameter vector, and so it is fitted, given standard errors,
laddered and plotted exactly like the effects of the vocabulary. CHANNEL is an equation (x,
gamma, phi, theta) or `load`, a force on the load that acts in all four (sim/terms_kernel.py).
A reading's error is no force: sensor terms (`sensor:`, ident/sensor_terms.py) share this
parser and compiler.
"""

from __future__ import annotations

import ast
import math
import re

import sympy

from antiswing.errors import InputError
from antiswing.sim import layout as ix
from antiswing.sim.effects.base import CHANNELS, Effect, EffectSpec, Param, make_spec
from antiswing.sim.terms_kernel import (ACC_VARIABLES, OP_ADD, OP_CONST, OP_MUL, OP_POW,
                                        OP_POWI, OP_UNARY0, OP_VAR, STACK, UNARY, VARIABLES)

PREFIX = "term:"
FUNCTIONS = {"sin": sympy.sin, "cos": sympy.cos, "tan": sympy.tan, "exp": sympy.exp,
             "log": sympy.log, "tanh": sympy.tanh, "sinh": sympy.sinh, "cosh": sympy.cosh,
             "sign": sympy.sign, "abs": sympy.Abs, "sqrt": sympy.sqrt, "atan": sympy.atan,
             "asin": sympy.asin, "acos": sympy.acos}
CONSTANTS = {"pi": sympy.pi}
_SYMPY_UNARY = {sympy.sin: "sin", sympy.cos: "cos", sympy.tan: "tan", sympy.exp: "exp",
                sympy.log: "log", sympy.tanh: "tanh", sympy.sinh: "sinh", sympy.cosh: "cosh",
                sympy.sign: "sign", sympy.Abs: "abs", sympy.atan: "atan", sympy.asin: "asin",
                sympy.acos: "acos"}
# A parameter given no bounds may range this far; its start (default 0) sets its scale.
DEFAULT_BOUND = 1.0e4
MAX_INSTRUCTIONS = 120  # one term's program (the kernel's term area holds a few such terms)
# a force term's channels: an equation, or `load`, a force on the load in all of them
TERM_CHANNELS = CHANNELS + ("load",)
UNITS = {"x": "m/s² (force over the trolley mass)", "gamma": "rad/s² (torque over J₀)",
         "phi": "rad/s² (torque over m L²)", "theta": "rad/s² (torque over m L²)",
         "load": "m/s² (a horizontal force on the load along the jib over the load mass)"}
_SETTING = re.compile(r"^\s*([A-Za-z_]\w*)\s*=\s*([^\[\]]+?)\s*(?:\[\s*([^,\]]+)\s*,\s*([^\]]+)"
                      r"\s*\])?\s*$")
_BINARY = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
           ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
           ast.Pow: lambda a, b: a ** b}


class _Refused(Exception):
    """A mistake in the formula at a character position (1-based, within the expression)."""

    def __init__(self, what: str, column: int):
        super().__init__(what)
        self.what, self.column = what, column


def _where(node: ast.AST) -> int:
    return getattr(node, "col_offset", 0) + 1


def _build(node: ast.AST, symbols: dict[str, sympy.Symbol]) -> sympy.Expr:
    """The sympy expression of a checked syntax-tree node."""
    if isinstance(node, ast.Expression):
        return _build(node.body, symbols)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise _Refused(f"{node.value!r} is not a number", _where(node))
        return sympy.Float(node.value) if isinstance(node.value, float) else \
            sympy.Integer(node.value)
    if isinstance(node, ast.BinOp):
        if type(node.op) not in _BINARY:
            hint = " (powers are **)" if isinstance(node.op, ast.BitXor) else ""
            raise _Refused(f"operator {type(node.op).__name__} is not allowed{hint}",
                           node.left.end_col_offset + 1)
        return _BINARY[type(node.op)](_build(node.left, symbols), _build(node.right, symbols))
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        value = _build(node.operand, symbols)
        return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, ast.Name):
        return _name(node, symbols)
    if isinstance(node, ast.Call):
        return _call(node, symbols)
    if isinstance(node, ast.Attribute):
        raise _Refused(f"attribute access (.{node.attr}) is not allowed",
                       node.value.end_col_offset + 1)
    raise _Refused(f"{type(node).__name__.lower()} is not allowed in a term", _where(node))


def _name(node: ast.Name, symbols: dict[str, sympy.Symbol]) -> sympy.Expr:
    name = node.id
    if name.startswith("__"):
        raise _Refused(f"{name} is not allowed (no imports or dunder names)", _where(node))
    if name in CONSTANTS:
        return CONSTANTS[name]
    if name in FUNCTIONS:
        raise _Refused(f"{name} is a function: call it as {name}(…)", _where(node))
    if name not in symbols:
        symbols[name] = sympy.Symbol(name, real=True)
    return symbols[name]


def _call(node: ast.Call, symbols: dict[str, sympy.Symbol]) -> sympy.Expr:
    if not isinstance(node.func, ast.Name):
        _build(node.func, symbols)  # refuses an attribute access or whatever it is
        raise _Refused("only the named functions can be called", _where(node))
    name = node.func.id
    if name.startswith("__"):
        raise _Refused(f"{name} is not allowed (no imports or dunder names)", _where(node))
    if name not in FUNCTIONS:
        raise _Refused(f"unknown function {name!r} (known: {', '.join(FUNCTIONS)})",
                       _where(node))
    if node.keywords or len(node.args) != 1:
        raise _Refused(f"{name} takes exactly one argument", _where(node))
    return FUNCTIONS[name](_build(node.args[0], symbols))


def parse_expression(text: str) -> sympy.Expr:
    """The sympy expression of a formula, or _Refused naming the mistake and its place."""
    if "__" in text:
        raise _Refused("dunder names (__…) are not allowed", text.index("__") + 1)
    try:
        tree = ast.parse(text.strip() and text, mode="eval")
    except SyntaxError as exc:
        raise _Refused(f"syntax error ({exc.msg})", exc.offset or 1) from None
    try:
        return _build(tree, {})
    except _Refused as exc:  # point past blanks, at the mistake itself
        while exc.column <= len(text) and text[exc.column - 1] == " ":
            exc.column += 1
        raise


# --- compiling to the kernel's program -------------------------------------------------------

def _emit(expr: sympy.Expr, params: list[str], out: list[tuple[int, float, str | None]]
          ) -> None:
    """Postfix instructions (opcode, argument, parameter name whose value is the argument)."""
    if expr.is_Symbol:
        if expr.name in VARIABLES:
            out.append((OP_VAR, float(VARIABLES.index(expr.name)), None))
        else:
            out.append((OP_CONST, 0.0, expr.name))
        return
    if expr.is_number:
        value = complex(expr.evalf())
        if value.imag != 0 or not math.isfinite(value.real):
            raise _Refused(f"the constant {expr} is not a finite real number", 1)
        out.append((OP_CONST, value.real, None))
        return
    if expr.is_Add or expr.is_Mul:
        first, *rest = expr.args
        _emit(first, params, out)
        for arg in rest:
            _emit(arg, params, out)
            out.append((OP_ADD if expr.is_Add else OP_MUL, 0.0, None))
        return
    if expr.is_Pow:
        base, power = expr.args
        _emit(base, params, out)
        if power.is_Integer:
            out.append((OP_POWI, float(power), None))
        elif power == sympy.Rational(1, 2):
            out.append((OP_UNARY0 + UNARY.index("sqrt"), 0.0, None))
        else:
            _emit(power, params, out)
            out.append((OP_POW, 0.0, None))
        return
    name = _SYMPY_UNARY.get(expr.func)
    if name is None:
        raise _Refused(f"{expr.func.__name__} cannot be compiled", 1)
    _emit(expr.args[0], params, out)
    out.append((OP_UNARY0 + UNARY.index(name), 0.0, None))


def emit(expr: sympy.Expr, out: list[tuple[int, float, str | None]]) -> None:
    """Append the postfix program of `expr` to `out` (a refused constant raises _Refused)."""
    _emit(expr, [], out)


def program_code(program: list[tuple[int, float, str | None]], values) -> list[float]:
    """The kernel's (opcode, argument) pairs of a program, parameter values written in."""
    code = []
    for op, arg, param in program:
        code += [op, values[param] if param is not None else arg]
    return code


def _stack_depth(program: list[tuple[int, float, str | None]]) -> int:
    depth = deepest = 0
    for op, _, _ in program:
        if op in (OP_CONST, OP_VAR):
            depth += 1
        elif op in (OP_ADD, OP_MUL, OP_POW):
            depth -= 1
        deepest = max(deepest, depth)
    return deepest


class TermEffect(Effect):
    """A user term: a generalised force on one channel, `expr` in the crane's variables."""

    smooth = True   # a formula, no switching: fitted with fine finite differences (fitting.py)

    def __init__(self, channel: str, text: str, expr: sympy.Expr, params: tuple[Param, ...]):
        self.channel, self.text, self.expr = channel, text, expr
        self.name = f"{PREFIX}{channel}:{text}"
        self.axes = ()
        self.params = params
        where = "a force on the load" if channel == "load" else f"on the {channel} equation"
        self.physics = f"user term {where}, in {UNITS[channel]}: {text}"
        self.program = []
        emit(expr, self.program)
        self.reads_acceleration = any(op == OP_VAR and int(arg) in ACC_VARIABLES
                                      for op, arg, _ in self.program)

    def apply(self, p, axis, values):
        at = ix.TERM_CODE
        for _ in range(int(p[ix.TERM_COUNT])):
            at += 2 + 2 * int(p[at + 1])
        if at + 2 + 2 * len(self.program) > ix.TERM_CODE + ix.TERM_AREA:
            raise InputError("the user terms are too long together for the kernel "
                             f"({ix.TERM_AREA} slots): shorten or drop one")
        p[at], p[at + 1] = TERM_CHANNELS.index(self.channel), len(self.program)
        p[at + 2:at + 2 + 2 * len(self.program)] = program_code(self.program, values)
        p[ix.TERM_COUNT] += 1
        if self.reads_acceleration:
            p[ix.TERM_USES_ACC] = 1.0


# --- the `term:` string ----------------------------------------------------------------------

def _setting(item: str, label: str, known: set[str]) -> tuple[str, float, float, float]:
    match = _SETTING.match(item)
    if not match:
        raise InputError(f"{label}: {item.strip()!r} is not NAME=START or NAME=START[LOW,HIGH]")
    name, *numbers = match.groups()
    if name not in known:
        raise InputError(f"{label}: {name!r} is no parameter of the expression "
                         f"(parameters: {', '.join(sorted(known)) or 'none'})")
    try:
        start = float(numbers[0])
        low, high = ((float(numbers[1]), float(numbers[2])) if numbers[1] is not None
                     else (-DEFAULT_BOUND * max(1.0, abs(start)),
                           DEFAULT_BOUND * max(1.0, abs(start))))
    except ValueError:
        raise InputError(f"{label}: {item.strip()!r} has a value that is not a number") from None
    if not all(map(math.isfinite, (start, low, high))) or not low <= start <= high or low == high:
        raise InputError(f"{label}: {name} needs LOW < HIGH and START within them, got "
                         f"{start:g} [{low:g}, {high:g}]")
    return name, start, low, high


def parse_parts(text: str, prefix: str = PREFIX, channels: tuple[str, ...] = TERM_CHANNELS
                ) -> tuple[str, str, sympy.Expr, tuple[Param, ...]]:
    """(channel, formula, expression, parameters at their starts) of one
    `PREFIX CHANNEL:EXPRESSION[; NAME=START[LOW,HIGH]; …]` (a force term's `term:` or a
    reading's `sensor:`, ident/sensor_terms.py); a mistake is an InputError of one line naming
    where it is."""
    head, *settings = text.strip().split(";")
    _, _, rest = head.partition(prefix)
    channel, sep, formula = rest.partition(":")
    channel = channel.strip()
    kind = prefix.rstrip(":")
    if not sep or channel not in channels:
        raise InputError(f"{text.strip()!r}: a {kind} is {prefix}CHANNEL:EXPRESSION with "
                         f"CHANNEL one of {', '.join(channels)}")
    formula = formula.strip()
    if not formula:
        raise InputError(f"{prefix}{channel}: the expression is empty")
    try:
        expr = parse_expression(formula)
    except _Refused as exc:
        raise InputError(f"{prefix}{channel}:{formula}: {exc.what}, at character "
                         f"{exc.column} of the expression ({_excerpt(formula, exc.column)})"
                         ) from None
    free = sorted(s.name for s in expr.free_symbols if s.name not in VARIABLES)
    label = f"{prefix}{channel}:{formula}"
    given = {}
    for item in settings:
        if item.strip():
            name, start, low, high = _setting(item, label, set(free))
            given[name] = (start, low, high)
    params = []
    for name in free:
        start, low, high = given.get(name, (0.0, -DEFAULT_BOUND, DEFAULT_BOUND))
        params.append(Param(name, "", low, high, start, abs(start) if start else 1.0,
                            f"a parameter of the user {kind}"))
    return channel, formula, expr, tuple(params)


def compiled(cls, prefix: str, channel: str, formula: str, expr: sympy.Expr,
             params: tuple[Param, ...]) -> EffectSpec:
    """The spec of effect class `cls` (TermEffect, or a reading's SensorTerm) at its starts:
    its program compiled, refused in one line when the kernel cannot run it."""
    label = f"{prefix}{channel}:{formula}"
    try:
        effect = cls(channel, formula, expr, params)
    except _Refused as exc:  # a constant such as log(0) that is no finite number
        raise InputError(f"{label}: {exc.what}") from None
    depth = _stack_depth(effect.program)
    if len(effect.program) > MAX_INSTRUCTIONS or depth > STACK:
        raise InputError(f"{label}: the expression is too long for the kernel "
                         f"({len(effect.program)} operations, at most {MAX_INSTRUCTIONS})")
    return make_spec(effect, None, use="start")


def parse_term(text: str) -> EffectSpec:
    """The effect spec of one `term:CHANNEL:EXPRESSION[; NAME=START[LOW,HIGH]; …]`, at its
    starting values; a mistake is an InputError of one line naming where it is."""
    return compiled(TermEffect, PREFIX, *parse_parts(text))


def _excerpt(formula: str, column: int) -> str:
    at = max(column - 1, 0)
    return f"here: {formula[at:at + 12]!r}" if at < len(formula) else "its end"
