"""Sensor terms (`sensor:CHANNEL:EXPRESSION`): the syntax and its refusals, the reading they
make of the true state, and the restart's inversion of the measurement path."""

import numpy as np
import pytest

from antiswing.cli import main
from antiswing.errors import InputError
from antiswing.ident import sensor_terms, workbench
from antiswing.ident.predict import restart_states
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.effects import get, make_spec


@pytest.mark.parametrize("text, what", [
    ("sensor:phi:(1+k)*phi_dot", "not phi_dot, at character 7 of the expression"),
    ("sensor:phi:k*x", "must contain phi"),
    ("sensor:phi:(1+k).real*phi", "attribute access (.real) is not allowed, at character 5"),
    ("sensor:phi:__import__('os')", "dunder names (__…) are not allowed, at character 1"),
    ("sensor:phi:foo(phi)", "unknown function 'foo'"),
    ("sensor:phi:phi*(1+", "syntax error ('(' was never closed), at character 5"),
    ("sensor:q:phi", "CHANNEL one of x, gamma, phi, theta"),
    ("sensor:phi:(1+k)*phi; k=2[-0.5,0.5]", "START within them"),
    ("sensor:phi:log(0)*phi", "not a finite real number"),
])
def test_a_bad_sensor_term_is_refused_in_one_line(text, what):
    with pytest.raises(InputError) as info:
        workbench.model_specs([text])
    assert "\n" not in str(info.value) and what in str(info.value)


def test_the_cli_refuses_a_bad_sensor_term_with_exit_2_and_one_line(tmp_path, capsys, clean):
    from antiswing.recording import write_recording

    path = tmp_path / "rec.csv"
    columns = {"t": clean.t, "u_x": clean.u[:, 0], "u_gamma": clean.u[:, 1]}
    columns.update({c: clean.y[:, i] for i, c in enumerate(("x", "gamma", "phi", "theta"))})
    write_recording(path, columns, clean.config, {})
    code = main(["model", "compare", str(path), "--model", "sensor:phi:(1+k)*phi_ddot"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "not phi_ddot, at character 7" in err


def test_a_sensor_term_sits_beside_effects_and_force_terms_in_one_value():
    specs = workbench.model_specs(["rail_tilt:x,sensor:phi:(1+k)*phi; k=0.1[-0.5,0.5]",
                                   "term:x:a*sin(2*pi*x/w + p); w=0.08"])
    assert [s.label for s in specs] == ["rail_tilt:x", "sensor:phi:(1+k)*phi",
                                        "term:x:a*sin(2*pi*x/w + p)"]
    assert specs[1].values == {"k": 0.1}


def _model(config, *texts, offset=None):
    specs = [workbench.model_specs([t])[0].with_values(v) for t, v in texts]
    if offset is not None:
        specs.insert(0, make_spec(get("sensor_offset"), "phi", {"offset": offset}))
    return CraneModel.from_config(config, specs)


def test_the_reading_is_the_formula_of_the_true_positions(config):
    model = _model(config, ("sensor:phi:(1+k)*phi + c*sin(theta)", {"k": 0.1, "c": 0.02}))
    truth = np.array([[0.6, 0.3, 0.2, -0.1], [0.5, -0.2, -0.05, 0.3]])
    read = model.measure(truth)
    assert np.allclose(read[:, [0, 1, 3]], truth[:, [0, 1, 3]])
    assert np.allclose(read[:, 2], 1.1 * truth[:, 2] + 0.02 * np.sin(truth[:, 3]))
    # the (W, H, 4) blocks of a prediction are read alike
    assert np.allclose(model.measure(truth[None])[0], read)


def test_the_restart_divides_a_scale_out_of_the_positions_and_rates(config, clean):
    """For a reading (1 + k) times the truth the inversion is a division, positions and rates;
    the other channels restart as measured."""
    model = _model(config, ("sensor:phi:(1+k)*phi", {"k": 0.1}))
    plain = CraneModel.from_config(config)
    at = np.arange(0, len(clean), 250)
    ours, theirs = (restart_states(clean, m, m.params(), at) for m in (model, plain))
    assert np.allclose(ours[:, 2], clean.y[at, 2] / 1.1, atol=1e-12)
    assert np.allclose(ours[:, 7], clean.yd[at, 2] / 1.1, atol=1e-10)
    keep = [i for i in range(ours.shape[1]) if i not in (2, 7)]
    assert np.allclose(ours[:, keep], theirs[:, keep])
    assert np.allclose(sensor_terms.true_accelerations(clean, model, at)[:, 2],
                       clean.ydd[at, 2] / 1.1, atol=1e-9)


def test_a_curved_reading_after_an_offset_is_inverted_by_newton(config):
    """Offset then a curved reading: the inversion is of the whole path, in its order."""
    model = _model(config, ("sensor:phi:phi + c*phi**3", {"c": 2.0}), offset=0.01)
    truth = np.array([[0.6, 0.0, 0.25, 0.0], [0.4, 0.1, -0.3, 0.05]])
    read = model.measure(truth)
    assert np.allclose(read[:, 2], (truth[:, 2] + 0.01) + 2.0 * (truth[:, 2] + 0.01) ** 3)
    positions, rates = sensor_terms.true_readings(model, read, np.ones((2, 4)))
    assert np.allclose(positions, truth, atol=1e-10)
    slope = 1.0 + 6.0 * (truth[:, 2] + 0.01) ** 2   # d reading / d φ
    assert np.allclose(rates[:, 2], 1.0 / slope, rtol=1e-5)
