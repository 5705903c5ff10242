"""Damping maps (33)-(35): roots checked against numpy.roots, perturbation theory and the
quasi-polynomial itself; the maxima compared with the paper's."""

import cmath
import math

import numpy as np
import pytest

from antiswing.control import damping as d
from antiswing.errors import InputError

A = 4 * math.pi ** 2


def test_companion_roots_match_numpy_roots():
    rng = np.random.default_rng(1)
    coeffs = rng.normal(size=(5, 9))
    batched = d.companion_roots(coeffs)
    for row, roots in zip(coeffs, batched):
        expected = np.sort_complex(np.roots(row[::-1]))
        np.testing.assert_allclose(np.sort_complex(roots), expected, rtol=1e-8, atol=1e-9)


def _exact_root(controller, k, tau):
    zeta, root = d.damping_ratio(controller, k, tau, exact=True)
    return complex(root)


def test_small_gain_matches_first_order_perturbation_of_the_swing_pole():
    # f(s) = (s²+a)Q(s) − K s² e^(−τs): near s0 = i√a, δs ≈ K s0 e^(−τ s0) / (2 Q(s0))
    k, tau = -0.5, 0.1
    s0 = 1j * math.sqrt(A)
    q = s0 ** 2 + 20 * s0 + 100
    predicted = s0 + k * s0 * cmath.exp(-tau * s0) / (2 * q)
    roots = d.newton_refine("delay", d.companion_roots(d.pade_coefficients("delay", k, tau)),
                            k, tau)
    nearest = roots[np.nanargmin(np.abs(roots - predicted))]
    assert abs(nearest - predicted) < 5 * abs(predicted - s0) ** 2 / abs(s0) + 1e-6
    assert nearest.real < 0   # the law damps with the paper's negative gain


@pytest.mark.parametrize("controller, k, tau", [("delay", -90.0, 0.1), ("delay2", 0.28, 0.27)])
def test_refined_roots_solve_the_quasi_polynomial(controller, k, tau):
    s = _exact_root(controller, k, tau)
    base = (s * s + A) * (s * s + 20 * s + 100)
    term = -s * s if controller == "delay" else s * s * (20 * s + 100)
    assert abs(base + k * term * cmath.exp(-tau * s)) < 1e-8 * abs(s) ** 4


def test_pade_order_20_is_close_to_exact():
    pade = d.damping_ratio("delay", -90.0, 0.1)[1]
    exact = _exact_root("delay", -90.0, 0.1)
    assert abs(complex(pade) - exact) / abs(exact) < 1e-3


def test_printed_sign_of_eq33_would_be_unstable_at_the_papers_point():
    # our (33) is the printed one with Kdel -> -Kdel: the printed form at Kdel = -90 is ours at +90
    assert np.isnan(d.damping_ratio("delay", 90.0, 0.1)[0])
    assert d.damping_ratio("delay", -90.0, 0.1)[0] > 0.35


def test_maps_have_maxima_near_the_papers():
    first = d.damping_map("delay", np.linspace(-300, 0, 61), np.linspace(0.01, 0.3, 59))
    zeta, k, tau = first.maximum()
    assert 0.40 < zeta < 0.47 and -120 < k < -50 and 0.08 < tau < 0.15
    second = d.damping_map("delay2", np.linspace(0, 1, 61), np.linspace(0.01, 0.6, 59))
    zeta, k, tau = second.maximum()
    assert 0.25 < zeta < 0.33 and 0.2 < k < 0.4 and 0.22 < tau < 0.34
    assert second.pade_error()["root_relative_max"] < 1e-2


def test_batched_map_equals_the_numpy_roots_loop():
    ks, taus = np.linspace(-200, 0, 7), np.linspace(0.02, 0.3, 6)
    fast = d.damping_map("delay", ks, taus).zeta
    slow = d.naive_damping_map("delay", ks, taus)
    np.testing.assert_allclose(fast, slow, atol=1e-7)


def test_swing_pd_design_damps_about_as_well_as_the_first_delay_controller():
    kp_s, kd_s, zeta = d.design_swing_pd()
    k, tau, zeta_delay = d.design_delay("delay")
    assert abs(zeta - zeta_delay) < 0.05
    roots = d.swing_pd_roots(kp_s, kd_s)
    assert (roots.real < 0).all()


def test_design_delay_finds_the_map_optimum():
    k, tau, zeta = d.design_delay("delay2")
    assert zeta == pytest.approx(float(d.damping_ratio("delay2", k, tau, exact=True)[0]))
    assert zeta > 0.27


@pytest.mark.parametrize("kp, kd", [(1e-300, 1e6), (5e-324, 1.0), (1e308, 1e308)])
@pytest.mark.parametrize("design", [lambda kp, kd: d.design_delay("delay", kp, kd),
                                    lambda kp, kd: d.design_delay("delay2", kp, kd),
                                    d.design_swing_pd])
def test_a_design_that_finds_nothing_stable_is_an_input_error(design, kp, kd):
    """Gains a typo can produce once gave "All-NaN slice encountered" (HTTP 500)."""
    with pytest.raises(InputError, match="no point of the .* grid is stable|could not be comp"):
        design(kp, kd)
