"""The Model tab's pieces that need no daemon: ghost geometry, worst-window shading, the ladder's
lines, a job's progress, refusals with line and column, the task runner's cancel."""

from __future__ import annotations

import math
import threading
import time

import httpx
import numpy as np
import pytest

from antiswing.console.client import refusal_error
from antiswing.console.diagnose_view import (candidate_html, residual_key,
                                             separating_experiment, unexplained_html)
from antiswing.console.jobs import Tasks, progress_fraction
from antiswing.console.ladder import params_lines
from antiswing.console.model_plots import fit_numbers_html, ladder_lines, worst_mask
from antiswing.console.model_tab import effect_labels, split_terms
from antiswing.console.replay import ReplayData
from antiswing.errors import ConflictError, InputError

H = 1.35


def prediction(measured_phi, predicted_phi, t=None) -> dict:
    n = len(measured_phi)
    t = np.arange(n) * 0.01 + 5.0 if t is None else t
    zeros = [0.0] * n
    channels = lambda phi: {"x": [0.5] * n, "gamma": zeros, "phi": list(phi), "theta": zeros}
    return {"t": list(t), "measured": channels(measured_phi),
            "predicted": channels(predicted_phi),
            "worst_windows": [{"start_s": 5.5, "error": 1.0}], "horizon_s": 0.2}


def test_the_ghost_distance_is_the_chord_between_the_two_swing_angles():
    # same trolley, cable L, angles 0 and a: the loads are 2 L sin(a/2) apart
    L, a = 0.9, 0.1
    data = ReplayData(prediction([0.0] * 10, [a] * 10), L)
    assert data.mean_distance(H) == pytest.approx(2 * L * math.sin(a / 2), rel=1e-12)
    assert ReplayData(prediction([a] * 10, [a] * 10), L).mean_distance(H) == 0.0


def test_the_replay_runs_from_zero_and_finds_its_worst_window():
    data = ReplayData(prediction([0.0] * 100, [0.0] * 100), 0.9)
    assert data.t[0] == 0.0 and data.duration == pytest.approx(0.99)
    assert data.worst_s == [pytest.approx(0.5)]
    assert data.index(0.505) == 50 and data.index(-1.0) == 0 and data.index(99.0) == 99


def test_the_worst_moment_is_where_the_ghost_is_farthest_inside_the_worst_window():
    # the prediction peels away linearly inside each 0.2 s window and snaps back at the next;
    # a larger peel outside the worst window [5.5, 5.7) must not be chosen
    t = np.arange(100) * 0.01 + 5.0
    peel = np.where((t >= 5.5) & (t < 5.7), 0.1 * ((t - 5.5) % 0.2), 0.0)
    peel[t >= 5.8] = 0.5
    data = ReplayData(prediction([0.0] * 100, peel, t), 0.9)
    assert data.worst == [(pytest.approx(0.5), pytest.approx(0.7))]
    assert data.worst_moment(0, H) == pytest.approx(0.69)


def test_worst_windows_are_shaded_from_their_start_for_one_horizon():
    t = np.arange(0.0, 3.0, 0.5)
    mask = worst_mask(t, [{"start_s": 1.0}, {"start_s": 2.0, "end_s": 3.0}], horizon_s=0.4)
    assert mask.tolist() == [0, 0, 1, 0, 1, 1]


def test_the_ladder_lines_carry_each_steps_error_and_fit():
    steps = [{"model": [], "normalised_error": 0.41234,
              "fit_percent": {"x": 61.2, "gamma": None, "phi": 74.5, "theta": None}},
             {"model": ["rail_tilt:x"], "normalised_error": 0.051,
              "fit_percent": {"x": 99.3, "gamma": None, "phi": 94.9, "theta": None}}]
    text = ladder_lines(steps)
    assert "**step 1** base: E = 0.4123" in text
    assert "**step 2** + rail_tilt:x: E = 0.0510" in text and "γ n/a" in text


def test_fit_numbers_show_each_channel_or_na():
    page = fit_numbers_html({"x": 97.25, "gamma": None, "phi": 12.0, "theta": 80.0})
    assert "97.2 %" in page and "n/a" in page and 'data-channel="theta"' in page


def test_params_are_listed_with_their_standard_errors():
    text = params_lines({"rail_tilt:x.tilt_rad": {"value": 0.030072, "stderr": 4.9e-05}})
    assert "`rail_tilt:x.tilt_rad` = 0.030072 ± 4.9e-05" in text


def test_a_candidate_block_escapes_the_daemons_words():
    block = candidate_html(1, {"effect": "stiction", "axis": "x", "error_reduction": 0.5,
                               "significant": True, "p_value": 1e-5,
                               "evidence": "force <rises> at rest"})
    assert "&lt;rises&gt;" in block and "50.0 %" in block and "significant" in block


def test_the_separating_experiment_is_the_daemons_proposal_or_the_drive_of_the_effect():
    alike = {"effect": "stiction", "axis": "gamma", "significant": True,
             "lookalikes": ["stribeck_friction:gamma"]}
    assert separating_experiment([alike]) == {"axes": ["gamma"]}
    proposal = {"axes": ["gamma"], "excitation": {"shape": "speed_sweep", "speeds": [0.05]}}
    other = {"axes": ["gamma"]}
    assert separating_experiment([{**alike, "lookalikes": ["stribeck_friction:gamma", "b"],
                                   "separating_experiment": [proposal, other]}]) == proposal
    assert separating_experiment([{**alike, "lookalikes": []}]) is None
    assert separating_experiment([{**alike, "significant": False}]) is None


@pytest.mark.parametrize("effect, axis, key", [
    ("rail_tilt", "x", "x_force_v~x_dot"), ("position_dependent_friction", "gamma",
                                            "gamma_torque_v~gamma"),
    ("swing_drag", "phi", "phi_acc~phi_dot"), ("sensor_offset", "theta", "theta_acc~theta"),
    ("cable_length", None, "phi_acc~phi")])
def test_each_candidate_is_pictured_against_the_state_it_acts_on(effect, axis, key):
    assert residual_key({"effect": effect, "axis": axis}) == key


def test_effect_labels_and_terms():
    assert effect_labels([{"effect": "rail_tilt", "axes": ["x"]},
                          {"effect": "cable_length", "axes": []}]) == \
        ["rail_tilt:x", "cable_length"]
    assert split_terms(" term: a*x, b ; stiction:x\n") == ["term: a*x, b", "stiction:x"]
    # a term's settings stay with it, as --model reads them
    assert split_terms("term:x:a*sin(2*pi*x/w + p); a=0.3[0,2]; w=0.08\nstiction:x;"
                       "sensor:phi:(1 + k)*phi; k=0.1") == [
        "term:x:a*sin(2*pi*x/w + p); a=0.3[0,2]; w=0.08", "stiction:x",
        "sensor:phi:(1 + k)*phi; k=0.1"]


def test_the_unexplained_part_shows_where_it_lives_and_the_proposed_term():
    block = unexplained_html({"channel": "x", "depends_on": ["x", "x_dot"],
                              "signature": "a trolley force that repeats every 0.080 m <of>",
                              "proposal": {"term": "term:x:a*sin(2*pi*x/w + p); a=0.3",
                                           "error_reduction": 0.91}})
    assert "in x, following x, x_dot" in block and "&lt;of&gt;" in block
    assert "term:x:a*sin(2*pi*x/w + p); a=0.3</code> removes 91 %" in block
    assert "no term of the library" in unexplained_html({"channel": "phi", "proposal": None})


@pytest.mark.parametrize("progress, fraction", [
    ({"step": 3, "of": 12}, 0.25), ({"step": 5, "of": 0}, None), (None, None),
    ({"step": 14, "of": 12}, 1.0)])
def test_progress_fraction(progress, fraction):
    assert progress_fraction(progress) == fraction


def test_a_refusal_names_the_line_and_column_of_the_file():
    response = httpx.Response(422, json={"error": "csv: not a number 'abc'", "field": "csv",
                                         "line": 7, "column": "phi"})
    error = refusal_error("POST", "/api/recordings/import", response)
    assert isinstance(error, InputError)
    assert str(error).endswith("(422): csv: not a number 'abc' (line 7, column phi)")


class SlowJobs:
    """A stand-in for the daemon's job routes: a job that runs until cancelled."""

    def __init__(self) -> None:
        self.cancelled: list[str] = []
        self.polls = 0

    def submit(self, recording, action, model, horizon_s) -> str:
        return "7"

    def job(self, job_id):
        self.polls += 1
        state = "cancelled" if job_id in self.cancelled else "running"
        return {"job": job_id, "state": state, "progress": {"step": 2, "of": 8, "text": "c 2/8"}}

    def cancel(self, job_id):
        self.cancelled.append(job_id)
        return {"job": job_id, "state": "cancelled"}


def test_cancel_frees_the_runner_at_once_and_drops_the_tasks_result():
    api, seen, shown = SlowJobs(), [], []
    tasks = Tasks(api, lambda fraction, text: seen.append((fraction, text)), shown.append,
                  poll_s=0.01)
    started = threading.Event()

    def task(runner):
        started.set()
        shown.append(runner.job("rec", "diagnose", [], 1.0))
    tasks.start("diagnose", task)
    started.wait(2)
    while api.polls < 2:
        time.sleep(0.01)
    assert tasks.busy and (0.25, "diagnose: c 2/8") in seen
    with pytest.raises(ConflictError, match="wait or Cancel"):
        tasks.start("compare", task)
    assert tasks.cancel() == "job 7 cancelled" and api.cancelled == ["7"]
    assert not tasks.busy          # a new task may start right away
    time.sleep(0.1)
    assert shown == []             # the cancelled task showed nothing, not even an error
