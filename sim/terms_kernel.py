"""User terms inside the plant kernel: a small stack machine that runs compiled expressions.

A user term (`term:CHANNEL:EXPRESSION`, ident/terms.py) is compiled to a postfix program of
(opcode, argument) pairs stored in the parameter vector's term area (layout.TERM_CODE), its
fitted parameters written in as constants. Programs are data, not code: the kernel is compiled
once and a new formula, or a fit trying new values, costs no numba compilation (a jitted
function per formula would recompile the whole parallel kernel, tens of seconds, for each).

Each term's value is added to its channel's equation in the units of that channel's
acceleration: x a force over the trolley mass M [m/s²], γ a torque over the jib inertia J₀
[rad/s²], φ and θ a torque over the load's m L² [rad/s²] (the units of swing damping);
`load` a horizontal force on the load along the jib over the load's mass m [m/s²], spread
over all four equations by ∂P/∂q (add_load_force).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from antiswing.sim import layout as ix

# opcodes (ident/terms.py emits them)
OP_CONST, OP_VAR, OP_ADD, OP_MUL, OP_POW, OP_POWI = 0, 1, 2, 3, 4, 5
UNARY = ("sin", "cos", "tan", "exp", "log", "tanh", "sinh", "cosh", "sign", "abs", "sqrt",
         "atan", "asin", "acos")
OP_UNARY0 = 10  # OP_UNARY0 + UNARY.index(name)
# variable indices of OP_VAR: time, positions, rates, accelerations (the last solve's),
# then the command voltages reaching the drives
VARIABLES = ("t", "x", "gamma", "phi", "theta", "x_dot", "gamma_dot", "phi_dot", "theta_dot",
             "x_ddot", "gamma_ddot", "phi_ddot", "theta_ddot", "u_x", "u_gamma")
ACC_VARIABLES = frozenset(range(9, 13))
LOAD = 4    # the channel code of a force on the load (`term:load:…`), after x, γ, φ, θ
STACK = 32  # deepest stack a program may need (ident/terms.py refuses deeper)
ACC_ITERATIONS = 2  # fixed-point passes of a term that reads accelerations


@njit(cache=True, inline="always")
def _variable(index, s, vx, vg, qdd):
    if index == 0:
        return s[ix.TIME]
    if index <= 4:
        return s[ix.X + index - 1]
    if index <= 8:
        return s[ix.XD + index - 5]
    if index <= 12:
        return qdd[index - 9]
    return vx if index == 13 else vg


@njit(cache=True, inline="always")
def _unary(code, a):
    if code == 0:
        return math.sin(a)
    if code == 1:
        return math.cos(a)
    if code == 2:
        return math.tan(a)
    if code == 3:
        return math.exp(min(a, 700.0))  # a fit's trial step must not overflow to inf
    if code == 4:
        return math.log(a) if a > 0.0 else -745.0
    if code == 5:
        return math.tanh(a)
    if code == 6:
        return math.sinh(max(min(a, 700.0), -700.0))
    if code == 7:
        return math.cosh(max(min(a, 700.0), -700.0))
    if code == 8:
        return 1.0 if a > 0.0 else (-1.0 if a < 0.0 else 0.0)
    if code == 9:
        return abs(a)
    if code == 10:
        return math.sqrt(a) if a > 0.0 else 0.0
    if code == 11:
        return math.atan(a)
    if code == 12:
        return math.asin(max(min(a, 1.0), -1.0))
    return math.acos(max(min(a, 1.0), -1.0))


@njit(cache=True)
def evaluate(p, at, n, s, vx, vg, qdd, stack):
    """Value of the program of n instructions starting at p[at] (pairs opcode, argument)."""
    top = 0
    for i in range(n):
        op, arg = p[at + 2 * i], p[at + 2 * i + 1]
        if op == OP_CONST:
            stack[top] = arg
            top += 1
        elif op == OP_VAR:
            stack[top] = _variable(int(arg), s, vx, vg, qdd)
            top += 1
        elif op == OP_ADD:
            top -= 1
            stack[top - 1] += stack[top]
        elif op == OP_MUL:
            top -= 1
            stack[top - 1] *= stack[top]
        elif op == OP_POW:
            top -= 1
            base, power = stack[top - 1], stack[top]
            stack[top - 1] = abs(base) ** power if base != 0.0 else 0.0
        elif op == OP_POWI:
            base = stack[top - 1]
            k = int(arg)
            value = 1.0
            for _ in range(abs(k)):
                value *= base
            if k < 0:
                value = 1.0 / value if value != 0.0 else 0.0
            stack[top - 1] = value
        else:
            stack[top - 1] = _unary(int(op) - OP_UNARY0, stack[top - 1])
    return stack[0]


@njit(cache=True, inline="always")
def channel_scale(p, s, channel):
    """Generalised force per unit of a term on `channel` (see the module docstring)."""
    if channel == 0:
        return p[ix.M_TROLLEY]
    if channel == 1:
        return p[ix.J0]
    return p[ix.M_LOAD] * s[ix.L] * s[ix.L]


@njit(cache=True, inline="always")
def add_load_force(p, s, value, rhs):
    """A horizontal force on the load along the jib, m·value, as the generalised forces
    F·∂P_r/∂q of the load's radial position P_r = x − L sin φ cos θ (sim/model.py): the one
    force then acts on the trolley, the jib (through the load's tangential offset L sin θ) and
    both swings, as wind on the load does."""
    force = p[ix.M_LOAD] * value
    L = s[ix.L]
    sp, cp = math.sin(s[ix.PHI]), math.cos(s[ix.PHI])
    st, ct = math.sin(s[ix.THETA]), math.cos(s[ix.THETA])
    rhs[0] += force
    rhs[1] -= force * L * st
    rhs[2] -= force * L * cp * ct
    rhs[3] += force * L * sp * st


@njit(cache=True, inline="always")
def add_terms(s, vx, vg, p, qdd, stack, rhs):
    """Add every user term's generalised force to the right-hand side."""
    at = ix.TERM_CODE
    for _ in range(int(p[ix.TERM_COUNT])):
        channel, n = int(p[at]), int(p[at + 1])
        value = evaluate(p, at + 2, n, s, vx, vg, qdd, stack)
        if channel == LOAD:
            add_load_force(p, s, value, rhs)
        else:
            rhs[channel] += channel_scale(p, s, channel) * value
        at += 2 + 2 * n


@njit(cache=True)
def evaluate_rows(code, n, positions, out):
    """out[k] = the program of n instructions in `code` (a reading's sensor term, ident/
    sensor_terms.py) evaluated on the positions x, γ, φ, θ of row k: the same stack machine as
    the force terms, so a formula means the same on both sides."""
    s = np.zeros(ix.N_STATE)
    qdd = np.zeros(4)
    stack = np.empty(STACK)
    for k in range(positions.shape[0]):
        for c in range(4):
            s[ix.X + c] = positions[k, c]
        out[k] = evaluate(code, 0, n, s, 0.0, 0.0, qdd, stack)
