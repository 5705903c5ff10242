"""The full nonlinear tower-crane equations: M(q) q̈ = b(q, q̇, L) + Q.

Coordinates: trolley radius x along the jib, slew γ, in-plane swing φ, out-of-plane swing θ,
cable length L(t) prescribed (hoisting). The load is a point mass m on the cable; seen in the
jib frame (e_r along the jib, e_t toward +γ, e_z up) it sits at

    P = (x − L sinφ cosθ,  L sinθ,  −L cosφ cosθ),

so φ > 0 when the load trails toward −x and θ > 0 when it is displaced toward +γ, the signs of
the paper's eqs. (1)-(4). The equations come from d'Alembert's principle, which for a point mass
on rheonomic coordinates is Lagrange's equations term for term:

    Σ_i  m (∂p/∂q_i)·p̈  +  M (∂r/∂q_i)·r̈  +  J₀ γ̈ δ_iγ  =  Q_i − m g ∂P_z/∂q_i,

with the inertial acceleration written in the rotating frame,
p̈ = P̈ + 2ω×Ṗ + ω̇×P + ω×(ω×P), ω = γ̇ e_z. Splitting p̈ = J q̈ + a₀ gives the mass matrix
m JᵀJ + M J_rᵀJ_r + J₀ e_γe_γᵀ and the bias b = −m Jᵀ(a₀ + g e_z) − M J_rᵀ a_r0.
`tests/sim/test_derivation.py` re-derives all of it from the Lagrangian with sympy.

Written as plain scalar code so that numba compiles it; callable from Python as it stands.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from antiswing.sim import layout as ix


@njit(cache=True)
def load_position(x, phi, theta, L):
    """Load position (P_r, P_t, P_z) relative to the slewing axis, in the jib frame."""
    return (x - L * math.sin(phi) * math.cos(theta), L * math.sin(theta),
            -L * math.cos(phi) * math.cos(theta))


@njit(cache=True, inline="always")
def load_motion(x, phi, theta, L, xd, phid, thetad, L_dot):
    """Load position P and its velocity Ṗ relative to the jib frame (rates as seen on the jib)."""
    sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    Pr, Pt, Pz = x - L * sp * ct, L * st, -L * cp * ct
    Pr_d = xd - L_dot * sp * ct - L * (cp * ct * phid - sp * st * thetad)
    Pt_d = L_dot * st + L * ct * thetad
    Pz_d = -L_dot * cp * ct + L * (sp * ct * phid + cp * st * thetad)
    return Pr, Pt, Pz, Pr_d, Pt_d, Pz_d


@njit(cache=True, inline="always")
def rigid_body(q, qd, L, L_dot, L_ddot, p, A, b):
    """Fill the mass matrix A (4×4) and the bias b (4) of the rigid crane; no drive or friction."""
    x, phi, theta = q[0], q[2], q[3]
    xd, gd, phid, thetad = qd[0], qd[1], qd[2], qd[3]
    m, M, J0, g = p[ix.M_LOAD], p[ix.M_TROLLEY], p[ix.J0], p[ix.GRAV]
    sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    Pr, Pt, Pz, Pr_d, Pt_d, Pz_d = load_motion(x, phi, theta, L, xd, phid, thetad, L_dot)
    # P̈ with q̈ = 0: velocity products and hoisting terms.
    w2 = phid * phid + thetad * thetad
    Pr_dd = (-L_ddot * sp * ct - 2.0 * L_dot * (cp * ct * phid - sp * st * thetad)
             + L * (sp * ct * w2 + 2.0 * cp * st * phid * thetad))
    Pt_dd = L_ddot * st + 2.0 * L_dot * ct * thetad - L * st * thetad * thetad
    Pz_dd = (-L_ddot * cp * ct + 2.0 * L_dot * (sp * ct * phid + cp * st * thetad)
             + L * (cp * ct * w2 - 2.0 * sp * st * phid * thetad))
    # Gravity in the jib frame: straight down, unless the jib is tilted (the rail_tilt effect),
    # which gives every body a component g·sin(tilt) toward −x of the jib.
    g_along, g_down = 0.0, g
    if p[ix.RAIL_TILT] != 0.0:
        g_along, g_down = g * math.sin(p[ix.RAIL_TILT]), g * math.cos(p[ix.RAIL_TILT])
    # a₀ = P̈₀ + 2ω×Ṗ + ω×(ω×P), with gravity moved to the left-hand side (− g_vec).
    ar = Pr_dd - 2.0 * gd * Pt_d - gd * gd * Pr + g_along
    at = Pt_dd + 2.0 * gd * Pr_d - gd * gd * Pt
    az = Pz_dd + g_down

    # Columns of J = ∂p/∂q in the jib frame (∂p/∂γ = e_z × P).
    Jg_r, Jg_t = -Pt, Pr
    Jp_r, Jp_z = -L * cp * ct, L * sp * ct
    Jt_r, Jt_t, Jt_z = L * sp * st, L * ct, L * cp * st

    A[0, 0] = M + m
    A[0, 1] = -m * Pt
    A[0, 2] = m * Jp_r
    A[0, 3] = m * Jt_r
    A[1, 1] = J0 + M * x * x + m * (Pr * Pr + Pt * Pt)
    A[1, 2] = m * Jg_r * Jp_r
    A[1, 3] = m * (Jg_r * Jt_r + Jg_t * Jt_t)
    A[2, 2] = m * L * L * ct * ct
    A[2, 3] = 0.0  # the swing coordinates are orthogonal: Jφ·Jθ = 0
    A[3, 3] = m * L * L
    for i in range(4):
        for j in range(i):
            A[i, j] = A[j, i]

    # Trolley: r = (x, 0, 0), r̈ with q̈ = 0 is (−xγ̇², 2ẋγ̇, 0).
    b[0] = -m * ar - M * (-x * gd * gd + g_along)
    b[1] = -m * (Jg_r * ar + Jg_t * at) - M * x * (2.0 * xd * gd)
    b[2] = -m * (Jp_r * ar + Jp_z * az)
    b[3] = -m * (Jt_r * ar + Jt_t * at + Jt_z * az)


@njit(cache=True)
def energy(s, p):
    """Kinetic plus potential energy of the crane [J] (zero potential at the trolley)."""
    x, phi, theta, L = s[ix.X], s[ix.PHI], s[ix.THETA], s[ix.L]
    xd, gd, phid, thetad, L_dot = s[ix.XD], s[ix.GAMMAD], s[ix.PHID], s[ix.THETAD], s[ix.LD]
    m, M, J0, g = p[ix.M_LOAD], p[ix.M_TROLLEY], p[ix.J0], p[ix.GRAV]
    Pr, Pt, Pz, Pr_d, Pt_d, Pz_d = load_motion(x, phi, theta, L, xd, phid, thetad, L_dot)
    vr, vt, vz = Pr_d - gd * Pt, Pt_d + gd * Pr, Pz_d  # inertial velocity: Ṗ + ω × P
    kinetic = 0.5 * (M * (xd * xd + x * x * gd * gd) + J0 * gd * gd
                     + m * (vr * vr + vt * vt + vz * vz))
    tilt = p[ix.RAIL_TILT]  # potential of gravity in the (possibly tilted) jib frame
    potential = m * g * (math.sin(tilt) * Pr + math.cos(tilt) * Pz) + M * g * math.sin(tilt) * x
    return kinetic + potential


@njit(cache=True, inline="always")
def solve4(A, b, out):
    """Solve the 4×4 system A out = b by Gaussian elimination with partial pivoting (A, b spoilt)."""
    n = 4
    for col in range(n):
        pivot = col
        for row in range(col + 1, n):
            if abs(A[row, col]) > abs(A[pivot, col]):
                pivot = row
        if pivot != col:
            for k in range(n):
                A[col, k], A[pivot, k] = A[pivot, k], A[col, k]
            b[col], b[pivot] = b[pivot], b[col]
        inv = 1.0 / A[col, col]
        for row in range(col + 1, n):
            factor = A[row, col] * inv
            if factor != 0.0:
                for k in range(col, n):
                    A[row, k] -= factor * A[col, k]
                b[row] -= factor * b[col]
    for row in range(n - 1, -1, -1):
        acc = b[row]
        for k in range(row + 1, n):
            acc -= A[row, k] * out[k]
        out[row] = acc / A[row, row]


def mass_matrix_and_bias(state: np.ndarray, params: np.ndarray, L_ddot: float = 0.0):
    """(A, b) of the rigid crane at a state vector: a convenience for tests and analysis."""
    A = np.zeros((4, 4))
    b = np.zeros(4)
    rigid_body(state[ix.X:ix.L], state[ix.XD:ix.LD], state[ix.L], state[ix.LD], L_ddot,
               params, A, b)
    return A, b
