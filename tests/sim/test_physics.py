"""Physics of the simulated crane against independent facts; the paper's linear models."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import simpson, solve_ivp
from scipy.special import ellipk

from antiswing.config import default_config
from antiswing.errors import InputError
from antiswing.sim import layout as ix
from antiswing.sim.integrator import derivative
from antiswing.sim.linear import (A_NORMALISED, Normalisation, linear_params, linear_rhs,
                                  linear_state_space, motor_voltages, normalised_actions,
                                  normalised_rhs, normalised_state_space,
                                  slew_action_from_translation, slew_as_translation)
from antiswing.sim.model import energy
from antiswing.sim.plant import as_inputs, simulate

CFG = default_config()
L0, G = CFG.crane.cable_length_m, CFG.crane.gravity_ms2
DT = 0.01


def _held(p):
    """Parameters whose drives never break away: the trolley and jib stay put (their friction
    holds far more than any swing can push), so the load is a pendulum on a fixed point."""
    q = np.array(p)
    for block in (ix.FRIC_X, ix.FRIC_G):
        q[block + ix.F_SP] = q[block + ix.F_SN] = 1e6
    return q


def _period(signal, dt=DT):
    """Mean period from upward zero crossings (linear interpolation between samples)."""
    k = np.flatnonzero((signal[:-1] < 0.0) & (signal[1:] >= 0.0))
    t = (k + signal[k] / (signal[k] - signal[k + 1])) * dt
    assert len(t) >= 3, "too few swings to measure a period"
    return (t[-1] - t[0]) / (len(t) - 1)


# --- the linear models (1)-(4), (6)-(17) ----------------------------------------------------

def test_linear_rhs_equals_state_space_at_the_frozen_radius():
    rng = np.random.default_rng(1)
    for _ in range(10):
        x0 = rng.uniform(0.1, 1.2)
        s, u = rng.normal(size=8), rng.normal(size=2)
        s[0] = x0
        A, B = linear_state_space(CFG, x0)
        np.testing.assert_allclose(linear_rhs(0.0, s, u, linear_params(CFG)), A @ s + B @ u,
                                   rtol=1e-12, atol=1e-12)


def test_linear_rhs_accepts_a_batch_of_states():
    rng = np.random.default_rng(2)
    states, u = rng.normal(size=(8, 5)), rng.normal(size=2)
    batch = linear_rhs(0.0, states, u, linear_params(CFG))
    for j in range(5):
        np.testing.assert_allclose(batch[:, j], linear_rhs(0.0, states[:, j], u,
                                                           linear_params(CFG)), rtol=1e-14)


def test_linear_swing_frequencies_are_the_coupled_pendulum_ones():
    """Cart-pendulum: ω² = g/L (1 + m/M). Pendulum on a jib of inertia J0 + M x² at radius x:
    ω² = g/L (1 + m x²/(J0 + M x²)) (eliminate γ̈ from the rigid-body equations at rest)."""
    m, M, J0 = CFG.crane.load_mass_kg, CFG.crane.trolley_mass_kg, CFG.crane.jib_inertia_kgm2
    x0 = 0.7
    A, _ = linear_state_space(CFG, x0)
    omegas = np.sort(np.abs(np.linalg.eigvals(A).imag))[-4::2]
    expected = np.sort([math.sqrt(G / L0 * (1 + m / M)),
                        math.sqrt(G / L0 * (1 + m * x0 ** 2 / (J0 + M * x0 ** 2)))])
    np.testing.assert_allclose(omegas, expected, rtol=1e-12)


def test_normalised_form_is_the_linear_model_in_scaled_units():
    """d/dτ of the normalised state = T · scale · d/dt of the state, with (10)-(11) as actions."""
    rng = np.random.default_rng(3)
    n = Normalisation.of(CFG)
    for _ in range(10):
        s, u = rng.normal(size=8), rng.normal(size=2)
        s[0] = rng.uniform(0.1, 1.2)
        actions = normalised_actions(CFG, s[0], s[2], s[3], *u)
        expected = n.state(linear_rhs(0.0, s, u, linear_params(CFG))) * n.T
        np.testing.assert_allclose(normalised_rhs(0.0, n.state(s), actions), expected,
                                   rtol=1e-10, atol=1e-10)


def test_normalised_constant_is_4_pi_squared_and_matches_the_state_space():
    n = Normalisation.of(CFG)
    assert G * n.T ** 2 / L0 == pytest.approx(A_NORMALISED, rel=1e-14)
    A, B = normalised_state_space(0.5)
    rng = np.random.default_rng(4)
    s, u = rng.normal(size=8), rng.normal(size=2)
    s[0] = 0.5
    np.testing.assert_allclose(normalised_rhs(0.0, s, u), A @ s + B @ u, rtol=1e-14)
    # a swing of the normalised model has period 1 in τ
    assert np.sort(np.abs(np.linalg.eigvals(A).imag))[-1] == pytest.approx(2 * math.pi)


def test_motor_voltages_invert_the_normalised_actions():
    rng = np.random.default_rng(5)
    x, phi, theta = 0.8, 0.05, -0.03
    u = rng.normal(size=2)
    back = motor_voltages(CFG, x, phi, theta, *normalised_actions(CFG, x, phi, theta, *u))
    np.testing.assert_allclose(back, u, rtol=1e-12)


def test_state_normalisation_round_trips_and_rejects_bad_shapes():
    n = Normalisation.of(CFG)
    s = np.arange(1.0, 9.0)
    np.testing.assert_allclose(n.dimensional_state(n.state(s)), s, rtol=1e-15)
    assert n.state(s)[0] == pytest.approx(1.0 / L0) and n.state(s)[4] == pytest.approx(5 * n.T / L0)
    assert n.seconds(n.time(2.5)) == pytest.approx(2.5)
    with pytest.raises(InputError, match="8 rows"):
        n.state(np.zeros(14))


def test_slewing_at_a_frozen_radius_looks_like_translation():
    """(13)-(15): with y = −x̄γ and V̄γ from V̄y, θ″ + aθ = y″ = V̄y."""
    x_norm, action_y, theta = 0.6, 0.37, 0.02
    action_gamma = slew_action_from_translation(action_y, x_norm)
    s = np.array([x_norm, 0.1, 0.0, theta, 0.0, 0.0, 0.0, 0.0])
    rates = normalised_rhs(0.0, s, (0.0, action_gamma))
    assert -x_norm * rates[5] == pytest.approx(action_y)
    assert rates[7] + A_NORMALISED * theta == pytest.approx(action_y)
    assert slew_as_translation(x_norm, 0.1) == pytest.approx(-0.06)
    with pytest.raises(InputError, match="x_norm"):
        slew_action_from_translation(1.0, 0.0)


@pytest.mark.parametrize("call,match", [
    (lambda: linear_rhs(0.0, np.zeros(14), (0.0, 0.0), linear_params(CFG)), "8 rows"),
    (lambda: linear_rhs(0.0, np.zeros(8), (1.0,), linear_params(CFG)), "2 inputs"),
    (lambda: normalised_rhs(0.0, np.zeros(7), (0.0, 0.0)), "8 rows"),
    (lambda: normalised_rhs(0.0, np.zeros(8), 1.0), "2 inputs"),
    (lambda: linear_state_space(CFG, math.nan), "x0 must be a finite radius"),
    (lambda: linear_state_space(CFG, "0.5"), "x0 must be a finite radius"),
    (lambda: normalised_state_space(math.inf), "x0_norm must be a finite radius"),
])
def test_linear_models_refuse_bad_arguments_by_name(call, match):
    with pytest.raises(InputError, match=match):
        call()


# The plant's state indices of the linear model's (x, γ, φ, θ, ẋ, γ̇, φ̇, θ̇).
LINEAR_IN_PLANT = [ix.X, ix.GAMMA, ix.PHI, ix.THETA, ix.XD, ix.GAMMAD, ix.PHID, ix.THETAD]


@pytest.mark.parametrize("x0", [0.3, 1.1])
def test_linear_model_is_the_exact_linearisation_of_the_plant_at_rest(x0):
    """(1)-(4) are not an approximation of their own kind: at rest they are the Jacobian of the
    full Lagrangian model (the dropped terms are all of second order)."""
    p = ix.frictionless(ix.base_params(CFG))
    rest = ix.initial_state(L0, x=x0, gamma=0.4)
    h = 1e-6
    jac_state, jac_input = np.zeros((8, 8)), np.zeros((8, 2))
    for j, index in enumerate(LINEAR_IN_PLANT):
        up, down = rest.copy(), rest.copy()
        up[index] += h
        down[index] -= h
        diff = derivative(up, 0.0, 0.0, 0.0, p) - derivative(down, 0.0, 0.0, 0.0, p)
        jac_state[:, j] = diff[LINEAR_IN_PLANT] / (2 * h)
    for j in range(2):
        u = np.zeros(2)
        u[j] = 1.0
        jac_input[:, j] = derivative(rest, u[0], u[1], 0.0, p)[LINEAR_IN_PLANT]
    A, B = linear_state_space(CFG, x0)
    np.testing.assert_allclose(jac_state, A, atol=1e-7)
    np.testing.assert_allclose(jac_input, B, atol=1e-12)


# --- small-angle limit: the nonlinear plant against (1)-(4) ---------------------------------

def _bang_bang(eps_x, eps_g, steps=400):
    """Accelerate for 1 s, brake for 1 s, coast: a small maneuver of both drives."""
    u = np.zeros((steps, 2))
    u[:100], u[100:200] = (eps_x, eps_g), (-eps_x, -eps_g)
    return u


def _linear_response(u, x0):
    """(1)-(4) integrated tightly with scipy over each constant-input segment."""
    out = [np.array([x0, 0, 0, 0, 0, 0, 0, 0], dtype=float)]
    for lo, hi in ((0, 100), (100, 200), (200, len(u))):
        t_eval = np.arange(1, hi - lo + 1) * DT
        sol = solve_ivp(linear_rhs, (0.0, t_eval[-1]), out[-1] if lo == 0 else out[-1][-1],
                        method="DOP853", t_eval=t_eval, rtol=1e-11, atol=1e-13,
                        args=(u[lo], linear_params(CFG)))
        out.append(sol.y.T)
    return np.vstack([out[0][None]] + out[1:])


def _relative_errors(eps_x, eps_g, x0=0.5):
    """Per channel (x, γ, φ, θ): max |nonlinear − linear| over the channel's linear excursion
    (absolute error where the linear model does not move the channel at all)."""
    u = _bang_bang(eps_x, eps_g)
    plant = simulate(ix.frictionless(ix.base_params(CFG)), ix.initial_state(L0, x=x0),
                     as_inputs(u[:, 0], u[:, 1]))[:, :4]
    lin = _linear_response(u, x0)[:, :4]
    excursion = np.max(np.abs(lin - lin[0]), axis=0)
    error = np.max(np.abs(plant - lin), axis=0)
    return np.where(excursion > 0, error / np.where(excursion > 0, excursion, 1.0), error)


# The neglected terms are products of small quantities (φ³, x γ̇², ẋ γ̇, φ̇² ...). Moving one
# drive, every product lands on a channel that the linear model moves to first order, so the
# relative error is second order in the amplitude; moving both, the centrifugal push x γ̇² (of
# second order) lands on x and φ, whose linear response is first order: relative error first
# order. The tolerances are the leading coefficient measured once with a 1.5x margin, and the
# order itself is checked by halving the amplitude.
@pytest.mark.parametrize("eps_x,eps_g,order,tolerance", [
    (0.25, 0.0, 2, (6.6e-4, 0.0, 8.6e-3, 0.0)),       # φ ≈ 4.3°
    (0.0, 0.25, 2, (1.4e-2, 1.6e-3, 1.5e-3, 4.9e-3)),  # θ ≈ 1.1°; x [m], φ [rad] absolute
    (0.075, 0.25, 1, (0.22, 0.21, 0.06, 0.13)),        # both: x pushed outward by x γ̇²
])
def test_small_motions_match_the_linear_model(eps_x, eps_g, order, tolerance):
    errors = _relative_errors(eps_x, eps_g)
    halved = _relative_errors(eps_x / 2, eps_g / 2)
    assert np.all(errors <= np.array(tolerance) + 1e-12), errors
    moving = errors > 1e-9
    assert np.all(errors[moving] / halved[moving] > 0.85 * 2 ** order), errors / halved


# --- conservation and free swing ------------------------------------------------------------

def _moving_state():
    s = ix.initial_state(L0, x=0.6, phi=0.8, theta=-0.5, phi_dot=0.3, theta_dot=-0.4)
    s[ix.XD], s[ix.GAMMAD] = 0.2, 0.5
    return s


def _energy_drift(substeps):
    p = ix.frictionless(ix.base_params(CFG))
    states = simulate(p, _moving_state(), np.zeros((1000, 3)), substeps=substeps)
    e = np.array([energy(s, p) for s in states])
    scale = CFG.crane.load_mass_kg * G * L0
    return np.max(np.abs(e - e[0])) / scale, states


def test_frictionless_unforced_motion_conserves_energy_to_integrator_accuracy():
    drift, states = _energy_drift(substeps=2)
    assert drift < 1e-8
    assert np.ptp(states[:, ix.PHI]) > 1.0 and np.ptp(states[:, ix.X]) > 1.0  # it did move
    finer, _ = _energy_drift(substeps=4)
    assert finer < drift / 8  # RK4: halving the step divides the error by ~16


@pytest.mark.parametrize("amplitude", [0.002, 0.5, 1.0, 1.5])
@pytest.mark.parametrize("angle", [ix.PHI, ix.THETA])
def test_pendulum_period_is_the_exact_elliptic_one(amplitude, angle):
    """T = 4√(L/g) K(sin²(φ0/2)); at small amplitude that is 2π√(L/g)."""
    state = ix.initial_state(L0, x=0.5)
    state[angle] = amplitude
    states = simulate(_held(ix.base_params(CFG)), state, np.zeros((2000, 3)))
    assert np.all(states[:, ix.XD] == 0.0) and np.all(states[:, ix.GAMMAD] == 0.0)
    exact = 4.0 * math.sqrt(L0 / G) * ellipk(math.sin(amplitude / 2) ** 2)
    assert _period(states[:, angle]) == pytest.approx(exact, rel=2e-5)
    if amplitude < 0.01:
        assert exact == pytest.approx(CFG.crane.swing_period_s, rel=1e-6)


def test_swing_under_a_free_trolley_has_the_cart_pendulum_period():
    m, M = CFG.crane.load_mass_kg, CFG.crane.trolley_mass_kg
    states = simulate(ix.frictionless(ix.base_params(CFG)), ix.initial_state(L0, phi=0.002),
                      np.zeros((2000, 3)))
    expected = 2 * math.pi / math.sqrt(G / L0 * (1 + m / M))
    assert _period(states[:, ix.PHI]) == pytest.approx(expected, rel=2e-5)


# --- sign conventions (docs/formats.md §2) --------------------------------------------------------

def _first_move(signal):
    return signal[np.flatnonzero(np.abs(signal) > 1e-12)[0]]


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_drive_steps_swing_the_load_the_documented_way(sign):
    p = ix.base_params(CFG)
    s0 = ix.initial_state(L0, x=0.5)
    trolley = simulate(p, s0, as_inputs(np.full(50, 3.0 * sign), 0.0))
    assert np.sign(_first_move(trolley[:, ix.X] - 0.5)) == sign
    assert np.sign(_first_move(trolley[:, ix.PHI])) == sign          # trails toward −x
    jib = simulate(p, s0, as_inputs(np.zeros(50), np.full(50, 3.0 * sign)))
    assert np.sign(_first_move(jib[:, ix.GAMMA])) == sign
    assert np.sign(_first_move(jib[:, ix.THETA])) == -sign           # lags behind the slew


# --- hoisting ------------------------------------------------------------------------------

def _hoist(state, L_dot, L_ddot, steps):
    state = np.array(state)
    state[ix.LD] = L_dot
    p = _held(ix.base_params(CFG))
    return p, simulate(p, state, as_inputs(np.zeros(steps), 0.0, np.full(steps, L_ddot)))


def test_hoisting_changes_energy_by_the_work_of_the_cable_tension():
    """Newton on the load hanging from a fixed point: tension
    T = m (g cosφ cosθ + L (φ̇² cos²θ + θ̇²) − L̈), and dE/dt = −T L̇."""
    p, states = _hoist(ix.initial_state(L0, x=0.5, phi=0.4, theta=0.25, phi_dot=0.5,
                                        theta_dot=-0.3), L_dot=-0.06, L_ddot=0.006, steps=1000)
    phi, theta, L = states[:, ix.PHI], states[:, ix.THETA], states[:, ix.L]
    tension = CFG.crane.load_mass_kg * (
        G * np.cos(phi) * np.cos(theta) - 0.006
        + L * (states[:, ix.PHID] ** 2 * np.cos(theta) ** 2 + states[:, ix.THETAD] ** 2))
    work = simpson(-tension * states[:, ix.LD], dx=DT)
    e = np.array([energy(s, p) for s in states])
    assert L[-1] == pytest.approx(0.6, rel=1e-9)
    assert abs(work) > 0.1
    assert e[-1] - e[0] == pytest.approx(work, rel=1e-6)


def test_slow_hoisting_keeps_the_adiabatic_invariant():
    """E/ω of a slowly hoisted pendulum is constant (its amplitude grows as L^(−3/4)); without
    the 2 L̇ φ̇ terms E/ω would instead scale as L², a factor 4 over this halving of L."""
    _, states = _hoist(ix.initial_state(L0, x=0.5, phi=0.05), L_dot=-0.015, L_ddot=0.0,
                       steps=3000)
    L, phi, phid = states[:, ix.L], states[:, ix.PHI], states[:, ix.PHID]
    swing_energy = 0.5 * L ** 2 * phid ** 2 + G * L * (1 - np.cos(phi))
    invariant = swing_energy / np.sqrt(G / L)
    one_period = int(CFG.crane.swing_period_s / DT)
    start, end = invariant[:one_period].mean(), invariant[-one_period // 2:].mean()
    assert L[-1] == pytest.approx(0.45, rel=1e-9)
    assert end == pytest.approx(start, rel=0.02)
    peaks = np.flatnonzero((phi[1:-1] > phi[:-2]) & (phi[1:-1] >= phi[2:])) + 1
    scaled = phi[peaks] * L[peaks] ** 0.75
    assert phi[peaks[-1]] > 1.5 * phi[peaks[0]]
    np.testing.assert_allclose(scaled, scaled[0], rtol=0.01)


def _load_kinematics(states):
    """World position of the load and the unit cable vector (trolley to load) per sample."""
    x, gamma, phi, theta = (states[:, i] for i in (ix.X, ix.GAMMA, ix.PHI, ix.THETA))
    c, s = np.cos(gamma), np.sin(gamma)
    rel = (-np.sin(phi) * np.cos(theta), np.sin(theta), -np.cos(phi) * np.cos(theta))
    cable = np.stack([c * rel[0] - s * rel[1], s * rel[0] + c * rel[1], rel[2]])
    trolley = np.stack([c * x, s * x, np.zeros_like(x)])
    return trolley + states[:, ix.L] * cable, cable


def test_energy_balance_of_a_hoisting_slewing_travelling_crane():
    """Everything moving and driven: ΔE = drive work + ∫ −T L̇ dt, with the cable tension from
    Newton on the load, T = −m (a + g e_z)·n, its acceleration a by second differences of its
    world position. Constant voltages, so the drive work is Q·Δq exactly."""
    p = ix.frictionless(ix.base_params(CFG))
    state = ix.initial_state(L0, x=0.6, phi=0.3, theta=0.2, phi_dot=0.4, theta_dot=-0.3)
    state[ix.XD], state[ix.GAMMAD], state[ix.LD] = 0.1, 0.5, -0.05
    u_x, u_gamma, L_ddot = 0.3, 0.2, 0.005
    states = simulate(p, state, as_inputs(np.full(1000, u_x), u_gamma, np.full(1000, L_ddot)))
    position, cable = _load_kinematics(states)
    accel = (position[:, 2:] - 2 * position[:, 1:-1] + position[:, :-2]) / DT ** 2
    accel[2] += G
    tension = -CFG.crane.load_mass_kg * np.einsum("ij,ij->j", accel, cable[:, 1:-1])
    cable_work = simpson(-tension * states[1:-1, ix.LD], dx=DT)
    inner = states[[1, -2]]
    drive_work = (p[ix.M_TROLLEY] * p[ix.KMX] * u_x * np.diff(inner[:, ix.X])[0]
                  + p[ix.J0] * p[ix.KMG] * u_gamma * np.diff(inner[:, ix.GAMMA])[0])
    change = energy(inner[1], p) - energy(inner[0], p)
    assert abs(cable_work) > 1.0 and abs(drive_work) > 1.0
    assert change - drive_work == pytest.approx(cable_work, rel=1e-4)
