"""A force on the load (`term:load:EXPRESSION`): one horizontal force along the jib, acting in
all four equations through the load's position, against the same force put on by hand."""

import math

import numpy as np
import pytest

from antiswing.errors import InputError
from antiswing.ident import terms, workbench
from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.model import rigid_body
from antiswing.sim.plant import simulate


def _by_hand(p, s, force):
    """Accelerations of a horizontal force along the jib on the load, from its virtual work:
    the load's radial place x − L sin φ cos θ moves by 1, −L cos φ cos θ, L sin φ sin θ per
    unit of x, φ, θ, and by −L sin θ per unit of slew (the load's tangential offset L sin θ
    turns about the mast)."""
    A, b = np.empty((4, 4)), np.empty(4)
    rigid_body(s[ix.X:ix.L], s[ix.XD:ix.LD], s[ix.L], s[ix.LD], 0.0, p, A, b)
    phi, theta, L = s[ix.PHI], s[ix.THETA], s[ix.L]
    Q = force * np.array([1.0, -L * math.sin(theta), -L * math.cos(phi) * math.cos(theta),
                          L * math.sin(phi) * math.sin(theta)])
    return np.linalg.solve(A, Q)


def test_a_load_force_acts_as_the_same_force_put_on_the_load_by_hand(config):
    model = CraneModel.from_config(config)
    base = model.params()
    per_kg = 0.4   # m/s² on the load: 0.24 N on the lab crane's 0.6 kg
    term = terms.parse_term(f"term:load:{per_kg}*cos(2*pi*t/1.5)")
    with_term = model.with_effects([term]).params()
    dt, steps = 0.001, 1500
    t = np.arange(steps) * dt
    u = np.column_stack([1.5 * np.sin(2.0 * t), 2.0 * np.sin(3.0 * t), np.zeros(steps)])
    state = model.initial_state(x=0.5)
    state[ix.PHI], state[ix.THETA] = 0.1, 0.08
    via_term = simulate(with_term, state, u, dt=dt, substeps=1)
    by_hand = np.empty_like(via_term)
    by_hand[0] = state
    for k in range(steps):
        s = by_hand[k]
        force = base[ix.M_LOAD] * per_kg * math.cos(2 * math.pi * s[ix.TIME] / 1.5)
        by_hand[k + 1] = simulate(base, s, u[k:k + 1], dt=dt, substeps=1)[1]
        by_hand[k + 1, ix.XD:ix.XD + 4] += _by_hand(base, s, force) * dt
    plain = simulate(base, state, u, dt=dt, substeps=1)
    for c in (ix.X, ix.GAMMA, ix.PHI, ix.THETA):
        effect = np.abs(plain[:, c] - by_hand[:, c]).max()
        assert effect > 1e-4, c   # the force moves every coordinate
        assert np.abs(via_term[:, c] - by_hand[:, c]).max() < 0.03 * effect, c


def test_a_load_term_is_given_like_any_term_and_a_sensor_term_has_no_load():
    spec = workbench.model_specs(["term:load:a*sin(2*pi*t/T + p); T=7[5,9]"])[0]
    assert spec.label == "term:load:a*sin(2*pi*t/T + p)" and spec.values["T"] == 7.0
    assert "a force on the load" in spec.effect.physics
    with pytest.raises(InputError, match="CHANNEL one of x, gamma, phi, theta$"):
        workbench.model_specs(["sensor:load:(1+k)*x"])
