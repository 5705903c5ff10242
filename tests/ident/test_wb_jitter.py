"""Jittered time stamps: every stretch of a recording is put on a uniform grid (measurements
interpolated at the grid's times, commands held), a late tick is jitter and a missing sample a
gap, and a recording already on its grid is read sample for sample."""

import numpy as np
import pytest

from antiswing.ident import workbench
from antiswing.ident.series import from_columns


def smooth(t):
    return {"x": 0.5 + 0.1 * np.sin(t), "gamma": 0.2 * np.sin(0.5 * t),
            "phi": 0.01 * np.sin(3 * t), "theta": 0.01 * np.cos(3 * t)}


def sampled(t, steps=None):
    """Columns measured at the times t (the values belong to those times), commands switching
    at each sample (a staircase; `steps` the value of each sample)."""
    steps = np.arange(t.size) % 7 - 3.0 if steps is None else steps
    return {"t": t, **smooth(t), "u_x": steps, "u_gamma": -steps}


@pytest.fixture
def jittered_times():
    t = np.arange(0.0, 10.0, 0.01)
    return t + np.random.default_rng(0).uniform(-0.002, 0.002, t.size)   # ±20 % of a step


def test_jittered_samples_are_read_on_the_grid_where_they_belong(config, jittered_times):
    series = from_columns(sampled(jittered_times), config)
    assert not series.gap_after.any() and len(series) == jittered_times.size
    assert np.ptp(np.diff(series.t)) < 1e-12 and series.dt == pytest.approx(0.01, rel=1e-3)
    truth = smooth(series.t)
    for i, name in enumerate(("x", "gamma", "phi", "theta")):
        error = np.abs(series.y[:, i] - truth[name]).max()
        # the value at the stamped time, not at the grid's: off by the rate times the jitter
        read_as_stamped = np.abs(sampled(jittered_times)[name] - truth[name]).max()
        assert error < 0.1 * read_as_stamped, name
    # each grid step holds the command of the sample stamped nearest it: its own
    assert np.array_equal(series.u[:, 0], sampled(jittered_times)["u_x"])


def test_a_late_tick_is_jitter_and_a_missing_sample_is_a_gap(config):
    t = np.arange(0.0, 10.0, 0.01)
    late = t.copy()
    late[300] += 0.004            # 4 ms late: intervals 14 ms then 6 ms
    assert not from_columns(sampled(late), config).gap_after.any()
    missing = np.delete(t, 500)   # one sample lost: a 20 ms interval
    series = from_columns(sampled(missing), config)
    assert np.flatnonzero(series.gap_after).tolist() == [499]


def test_a_recording_on_its_grid_is_kept_sample_for_sample(config):
    t = np.arange(0.0, 10.0, 0.01)
    columns = sampled(t)
    series = from_columns(columns, config)
    assert np.array_equal(series.t, t) and np.array_equal(series.y[:, 0], columns["x"])


def test_a_lab_recording_with_jittered_stamps_compares_as_well_as_on_its_grid(config):
    """A simulated identification run sampled at jittered times (±2 ms: the values belong to
    the stamped times) predicts as well as the same run on its grid; it was refused as having
    no gap-free second before."""
    from antiswing.ident import synth

    columns = synth.generate(config, seconds=20.0, seed=3)
    t = columns["t"]
    stamps = t + np.random.default_rng(1).uniform(-0.002, 0.002, t.size)
    stamps[0] = t[0]
    moved = {name: (np.interp(stamps, t, v) if name not in ("u_x", "u_gamma") else v)
             for name, v in columns.items() if name != "t"}
    on_grid = workbench.compare(from_columns(columns, config))["fit_percent"]
    jittered = workbench.compare(from_columns({"t": stamps, **moved}, config))["fit_percent"]
    for channel in on_grid:
        assert jittered[channel] == pytest.approx(on_grid[channel], abs=0.5), channel
