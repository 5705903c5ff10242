"""Result summaries and chart data of the console, on recordings with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from antiswing.console.plots import (MAX_POINTS, arrival_time, decimated, recording_from_csv,
                                     swing_summary, with_fallback)
from antiswing.errors import RecordingError
from antiswing.recording import write_recording

OMEGA = 2 * math.pi / 1.9   # a swing period of the nominal 0.9 m cable


def _maneuver_columns(peak: float, residual: float, arrive: float = 2.0) -> dict:
    """A move that ramps x_ref for `arrive` s, swinging `peak` rad, then `residual` rad."""
    t = np.arange(0.0, 8.0, 0.01)
    x_ref = 0.3 + 0.5 * np.clip(t / arrive, 0.0, 1.0)
    phi = np.where(t < arrive, peak, residual) * np.sin(OMEGA * t)
    zeros = np.zeros_like(t)
    return {"t": t, "x": x_ref, "gamma": zeros, "phi": phi, "theta": zeros, "u_x": zeros,
            "u_gamma": zeros, "x_ref": x_ref, "gamma_ref": zeros}


def test_swing_summary_reads_peak_and_residual_swing_of_a_known_run(tmp_path):
    path = write_recording(tmp_path / "run.csv", _maneuver_columns(0.2, 0.01), None)
    summary = swing_summary(recording_from_csv(path.read_text(), "run"))
    assert summary["arrival_s"] == pytest.approx(2.0, abs=0.011)
    # sampled at 100 Hz a sine's maximum is within 0.1 % of its amplitude
    assert summary["peak_swing_deg"] == pytest.approx(math.degrees(0.2), rel=2e-3)
    assert summary["residual_swing_deg"] == pytest.approx(math.degrees(0.01), rel=2e-3)


def test_a_run_with_no_reference_arrives_at_its_start():
    t = np.linspace(0, 1, 11)
    assert arrival_time(t, np.full(11, 0.4)) == 0.0
    assert arrival_time(t, np.r_[np.zeros(5), np.ones(6)], np.zeros(11)) == pytest.approx(0.5)


def test_a_recording_fetched_from_the_daemon_is_read_by_the_strict_reader():
    text = "t,x,gamma,phi,theta,u_x,u_gamma\n0,0.3,0,0,0,0,0\n0.01,0.3,0,0.001,0,1.5,0\n"
    recording = recording_from_csv(text)
    assert len(recording) == 2 and recording["u_x"][1] == 1.5
    with pytest.raises(RecordingError, match="phi"):
        recording_from_csv("t,x,gamma,theta,u_x,u_gamma\n0,0,0,0,0,0\n")
    with pytest.raises(RecordingError):
        recording_from_csv("t,x,gamma,phi,theta,u_x,u_gamma\n0,0.3,zero,0,0,0,0\n")


def test_decimation_bounds_the_chart_and_keeps_the_last_sample():
    values = np.arange(10_001.0)
    small = decimated(values)
    assert len(small) <= MAX_POINTS + 1 and small[-1] == 10_000.0 and small[0] == 0.0
    assert np.all(np.diff(small) > 0)
    assert decimated(values[:100]) is not None and len(decimated(values[:100])) == 100


def test_a_missing_reference_is_drawn_at_the_measurement():
    ref = np.array([np.nan, 0.5, np.nan])
    np.testing.assert_array_equal(with_fallback(ref, np.array([0.1, 0.2, 0.3])), [0.1, 0.5, 0.3])
