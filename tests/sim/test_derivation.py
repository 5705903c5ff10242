"""Re-derive the crane's equations from its Lagrangian with sympy and check the runtime model."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp

from antiswing.config import default_config
from antiswing.sim import layout as ix
from antiswing.sim.integrator import derivative
from antiswing.sim.model import energy, mass_matrix_and_bias

RTOL = 1e-9  # both sides are double-precision evaluations of the same closed form


@functools.lru_cache(maxsize=1)
def lagrangian_model():
    """Numeric functions (mass matrix, bias, energy) of the crane, derived from scratch.

    Trolley of mass M at radius x on a jib of inertia J0 slewing by γ; point load m on a cable of
    prescribed length L(t); load at P = (x − L sinφ cosθ, L sinθ, −L cosφ cosθ) in the jib frame,
    rotated by γ about the vertical; gravity −g e_z. Euler–Lagrange with the drive forces as the
    only generalized forces: M(q) q̈ = bias(q, q̇, L, L̇, L̈) + Q.
    """
    t = sp.Symbol("t")
    m, M, J0, g = sp.symbols("m M J0 g", positive=True)
    coords = [sp.Function(name)(t) for name in ("x", "gamma", "phi", "theta")]
    x, gamma, phi, theta = coords
    L = sp.Function("L")(t)
    rotation = sp.Matrix([[sp.cos(gamma), -sp.sin(gamma), 0],
                          [sp.sin(gamma), sp.cos(gamma), 0],
                          [0, 0, 1]])
    load = rotation * sp.Matrix([x - L * sp.sin(phi) * sp.cos(theta), L * sp.sin(theta),
                                 -L * sp.cos(phi) * sp.cos(theta)])
    trolley = rotation * sp.Matrix([x, 0, 0])
    v_load, v_trolley = load.diff(t), trolley.diff(t)
    kinetic = (m * v_load.dot(v_load) + M * v_trolley.dot(v_trolley)
               + J0 * gamma.diff(t) ** 2) / 2
    potential = m * g * load[2]
    lagrangian = kinetic - potential
    equations = [sp.diff(lagrangian.diff(q.diff(t)), t) - lagrangian.diff(q) for q in coords]

    # Replace the time functions by plain symbols, highest derivatives first.
    q_s = sp.symbols("x gamma phi theta")
    qd_s = sp.symbols("xd gammad phid thetad")
    qdd_s = sp.symbols("xdd gammadd phidd thetadd")
    L_s, Ld_s, Ldd_s = sp.symbols("L Ld Ldd")
    plain = {}
    for q, a, v, p in zip(coords, qdd_s, qd_s, q_s):
        plain.update({q.diff(t, 2): a, q.diff(t): v})
    plain.update({L.diff(t, 2): Ldd_s, L.diff(t): Ld_s})
    second = {q: p for q, p in zip(coords, q_s)} | {L: L_s}

    def to_symbols(expr):
        return expr.subs(plain).subs(second)

    residuals = sp.Matrix([to_symbols(e) for e in equations])
    mass = residuals.jacobian(qdd_s)
    bias = -residuals.subs(dict.fromkeys(qdd_s, 0))
    total_energy = to_symbols(kinetic + potential)
    args = (q_s, qd_s, L_s, Ld_s, Ldd_s, (m, M, J0, g))
    return (sp.lambdify(args, mass, cse=True), sp.lambdify(args, bias, cse=True),
            sp.lambdify(args, total_energy, cse=True))


def _random_state(rng, large=True):
    """A state with large angles, fast rates and a hoisting cable (modes 'slipping')."""
    s = np.zeros(ix.N_STATE)
    span = 1.3 if large else 0.05
    s[ix.X] = rng.uniform(-0.2, 1.5)
    s[ix.GAMMA] = rng.uniform(-np.pi, np.pi)
    s[ix.PHI], s[ix.THETA] = rng.uniform(-span, span, 2)
    s[ix.L] = rng.uniform(0.2, 3.0)
    s[ix.XD:ix.LD + 1] = rng.uniform(-2.0, 2.0, 5)
    s[ix.MODE_X] = s[ix.MODE_G] = 1.0
    return s


def _random_params(rng):
    p = ix.base_params(default_config())
    p[ix.M_TROLLEY], p[ix.M_LOAD] = rng.uniform(0.5, 5.0), rng.uniform(0.1, 3.0)
    p[ix.J0], p[ix.GRAV] = rng.uniform(0.2, 4.0), rng.uniform(1.0, 12.0)
    return p


def _reference(s, p, L_ddot):
    """Mass matrix, bias and energy of the sympy derivation at a kernel state."""
    mass_fn, bias_fn, energy_fn = lagrangian_model()
    args = (tuple(s[ix.X:ix.L]), tuple(s[ix.XD:ix.LD]), s[ix.L], s[ix.LD], L_ddot,
            (p[ix.M_LOAD], p[ix.M_TROLLEY], p[ix.J0], p[ix.GRAV]))
    return (np.array(mass_fn(*args), dtype=float), np.array(bias_fn(*args), dtype=float).ravel(),
            float(energy_fn(*args)))


def _assert_close(actual, expected, what):
    scale = max(np.max(np.abs(expected)), 1.0)
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=RTOL * scale, err_msg=what)


STATES = [(seed, large) for seed in range(40) for large in (True, False)]


@pytest.mark.parametrize("seed,large", STATES)
def test_mass_matrix_bias_and_energy_match_lagrangian(seed, large):
    rng = np.random.default_rng(seed)
    s, p = _random_state(rng, large), _random_params(rng)
    L_ddot = rng.uniform(-3.0, 3.0)
    mass_ref, bias_ref, energy_ref = _reference(s, p, L_ddot)
    mass, bias = mass_matrix_and_bias(s, p, L_ddot)
    _assert_close(mass, mass_ref, "mass matrix")
    _assert_close(bias, bias_ref, "bias")
    _assert_close(energy(s, p), energy_ref, "energy")


@pytest.mark.parametrize("seed", range(20))
def test_kernel_accelerations_match_lagrangian_with_drives(seed):
    """The kernel's q̈ with friction zeroed = M⁻¹(bias + Q), Q = (M·Kmx·Vx, J0·Kmγ·Vγ, 0, 0)."""
    rng = np.random.default_rng(1000 + seed)
    s, p = _random_state(rng), ix.frictionless(_random_params(rng))
    vx, vg, L_ddot = rng.uniform(-10.0, 10.0), rng.uniform(-10.0, 10.0), rng.uniform(-3.0, 3.0)
    mass_ref, bias_ref, _ = _reference(s, p, L_ddot)
    drive = np.array([p[ix.M_TROLLEY] * p[ix.KMX] * vx, p[ix.J0] * p[ix.KMG] * vg, 0.0, 0.0])
    qdd_ref = np.linalg.solve(mass_ref, bias_ref + drive)
    out = derivative(s, vx, vg, L_ddot, p)
    _assert_close(out[ix.XD:ix.LD], qdd_ref, "accelerations")
    _assert_close(out[ix.X:ix.L], s[ix.XD:ix.LD], "rates")
    assert out[ix.L] == s[ix.LD] and out[ix.LD] == L_ddot


def test_reference_derivation_is_not_trivially_zero():
    """Guard against a derivation that agrees because it lost its terms: at rest with a swing
    the bias is the gravity restoring torque −m g L sinφ cosθ on φ (a textbook pendulum)."""
    s = np.zeros(ix.N_STATE)
    s[ix.PHI], s[ix.L] = 0.4, 1.0
    p = ix.base_params(default_config())
    _, bias_ref, _ = _reference(s, p, 0.0)
    expected = -p[ix.M_LOAD] * p[ix.GRAV] * s[ix.L] * np.sin(0.4)
    assert bias_ref[2] == pytest.approx(expected, rel=1e-12)
