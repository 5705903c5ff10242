"""The fuzzy controller: the sets of Fig. 9, the worked example of section 4.2.2, the generated
table's symmetry, and the tuning of the future-work section."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from antiswing.control import fuzzy as fz
from antiswing.control import fuzzy_design as fd
from antiswing.control import linear_loop as ll
from antiswing.errors import InputError

ZO, PS, NM, NS, PM, PB = (fz.LABELS.index(n) for n in ("ZO", "PS", "NM", "NS", "PM", "PB"))


def test_worked_example_memberships():
    m = fz.memberships([0.2, -0.6, 0.9])
    assert m[0, ZO] == pytest.approx(0.4) and m[0, PS] == pytest.approx(0.6)
    assert m[1, NM] == pytest.approx(0.8) and m[1, NS] == pytest.approx(0.2)
    assert m[2, PM] == pytest.approx(0.3) and m[2, PB] == pytest.approx(0.7)


def test_worked_example_rule_degree_is_0_224():
    assert fz.example_rule_degree() == pytest.approx(0.224)
    table = fz.wang_mendel([0.2], [-0.6], [0.9])
    assert table.labels[ZO, NM] == PB


@given(st.floats(-2.0, 2.0), st.floats(0.05, 0.45), st.floats(0.5, 0.95))
def test_sets_are_a_partition_of_unity(x, a, b):
    m = fz.memberships(x, a, b)
    assert m.sum() == pytest.approx(1.0)
    assert (m >= 0).all() and np.count_nonzero(m) <= 2


def test_bad_membership_parameters_are_refused():
    with pytest.raises(InputError, match="0 < a < b < 1"):
        fz.peaks(0.7, 0.5)


def test_generated_table_is_antisymmetric_with_zo_at_the_centre():
    table = fd.generate_rules()
    labels = table.labels - 3           # -3..3
    np.testing.assert_array_equal(labels, -labels[::-1, ::-1])
    assert table.labels[ZO, ZO] == ZO
    assert table.filled.all()           # the mapping runs reach every cell


def test_generated_table_follows_the_delay_law_in_sign():
    table = fd.generate_rules()
    # y ≈ φ(τ − τdel)/φmax: positive swing with no rate gives a positive output, and at zero
    # swing a positive rate (the delayed swing is smaller) gives a negative one
    assert table.labels[fz.LABELS.index("PB"), ZO] > ZO
    assert table.labels[ZO, fz.LABELS.index("PB")] < ZO


@settings(max_examples=50)
@given(st.floats(-0.3, 0.3), st.floats(-3.0, 3.0))
def test_scalar_law_matches_the_compiled_one_and_is_odd(phi, rate):
    law = fd.fuzzy_law()
    scalars, p, centres = ll.Law(ll.LAW_FUZZY, fuzzy=law).arrays()
    compiled = scalars[6] * ll._fuzzy(p, centres, scalars[4] * phi, scalars[5] * rate)
    assert law(phi, rate) == pytest.approx(compiled, abs=1e-12)
    assert law(-phi, -rate) == pytest.approx(-law(phi, rate), abs=1e-12)


def test_mapped_fuzzy_damps_like_the_delay_controller_on_the_linear_model():
    runs = [ll.Scenario(0.0, math.radians(8.0)), ll.Scenario(0.83)]
    _, fuzzy, _, _ = ll.simulate(ll.Law(ll.LAW_FUZZY, fuzzy=fd.fuzzy_law()), runs)
    _, delay, _, _ = ll.simulate(ll.Law(ll.LAW_DELAY, k_del=fd.K_DEL, tau_del=fd.TAU_DEL), runs)
    late = slice(-200, None)   # the last swing period
    assert np.abs(fuzzy[:, late, 2]).max() < 0.1 * math.radians(8.0)
    assert np.abs(fuzzy[:, late, 2]).max() < 5 * np.abs(delay[:, late, 2]).max() + 1e-4


def test_rules_parameter_is_validated():
    with pytest.raises(InputError, match="7 rows of 7 labels"):
        fd.fuzzy_law([["ZO"] * 7] * 6)
    with pytest.raises(InputError, match="7 rows of 7 labels"):
        fd.fuzzy_law([["XX"] * 7] * 7)


def test_tuning_lowers_the_stated_cost():
    tuned, before, after = fd.tune(max_evaluations=60)
    assert after < before
    assert fd.cost(tuned) == pytest.approx(after, rel=1e-9)
    assert 0 < tuned.a < tuned.b < 1


def test_settling_time_of_an_undamped_swing_is_the_whole_run_and_of_rest_zero():
    runs = [ll.Scenario(0.0, math.radians(2.0)), ll.Scenario(0.0, 0.0)]
    _, states, _, _ = ll.simulate(ll.Law(ll.LAW_NONE), runs, duration=3.0)
    np.testing.assert_allclose(fd.settling_times(states, runs), [3.0, 0.0], atol=ll.STEP)


def test_cells_without_data_are_filled_from_their_neighbours_and_marked():
    # samples on the diagonal band only: the far corners get no data
    x = np.linspace(-0.5, 0.5, 101)
    table = fz.wang_mendel(x, x, -x)
    assert not table.filled[0, 6] and table.degree[0, 6] == 0.0
    assert table.filled[ZO, ZO] and table.labels[ZO, ZO] == ZO
    assert "no data reached this cell" in table.format()
    labels = table.labels - 3
    np.testing.assert_array_equal(labels, -labels[::-1, ::-1])
