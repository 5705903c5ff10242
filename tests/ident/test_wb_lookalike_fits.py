"""Look-alikes ordered by their fits on the whole recording (diagnose._whole_fits): the fit of
each must reach its valley, not the first ledge of the friction's rough error.

With Stribeck friction the prediction error is piecewise smooth: a slightly higher Stribeck
level or speed makes the trolley stick at a reversal it slid through, and the error jumps.
On top of Stribeck, a delay and a motor lag are look-alikes; each is fitted with the friction
from where its joint held-out rescoring left it (a few per cent off):

- 60 s, 10 ms delay hidden (the bench's case): from those starts least squares left the delay
  on a ledge, 1.8× above the valley (whole-recording error 14.9e-5 against the lag's 13.2e-5),
  and the luckier lag came first. A cloud of starts about the start (fitting.best_starts)
  reaches the valley: 8.4e-5 against 13.0e-5.
- 30 s, delay hidden, seed 2: from the cloud alone (of 16 points) the delay stopped 1.5×
  above the valley the lag's fit had found for the friction; started there too (the second
  round of diagnose._whole_fits), it wins.
- 30 s, 10 ms lag hidden: the symmetric check, the lag must stay ahead (the search is not a
  preference for the delay).

The starts are the joint rescorings' values on these recordings (rounded): the second
diagnose of `--auto` produces them in a minute; this tests the comparison alone.
"""

import numpy as np
import pytest

from antiswing.ident import diagnose as dg
from antiswing.ident import workbench
from antiswing.ident.objective import channel_spread
from antiswing.ident.predict import windows
from antiswing.sim.effects import get, make_spec

STRIBECK = {"static_excess_v": 1.0, "stribeck_speed": 0.03}
HIDDEN = {"input_delay:x": ("input_delay", {"delay_s": 0.01}),
          "motor_lag:x": ("motor_lag", {"tau_s": 0.01})}

# hidden, seconds, seed: {candidate: (its value, Stribeck level [V] and speed [m/s] refitted
# along with it)}
CASES = {
    "delay-60s": ("input_delay:x", 60.0, 1, {"input_delay:x": (0.0079, 0.984, 0.0338),
                                              "motor_lag:x": (0.0102, 0.977, 0.0336)}),
    "delay-30s": ("input_delay:x", 30.0, 2, {"input_delay:x": (0.0088, 1.020, 0.0281),
                                              "motor_lag:x": (0.0096, 1.021, 0.0264)}),
    "lag-30s": ("motor_lag:x", 30.0, 1, {"input_delay:x": (0.0088, 0.994, 0.0318),
                                          "motor_lag:x": (0.0102, 0.994, 0.0301)}),
}


def _stribeck(level, speed):
    return make_spec(get("stribeck_friction"), "x",
                     {"static_excess_v": level, "stribeck_speed": speed})


def _scored(label, value, level, speed):
    spec = make_spec(get(HIDDEN[label][0]), "x", use="start")
    item = dg.Scored(spec, np.zeros(1), np.zeros((1, 1, 4)), np.array([value]),
                     np.zeros(1))
    item.refitted = (_stribeck(level, speed),)
    return item


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_the_hidden_one_of_two_lookalikes_fits_the_whole_recording_better(case, recordings):
    hidden_label, seconds, seed, starts = CASES[case]
    name, truth = HIDDEN[hidden_label]
    series = recordings([_stribeck(1.0, 0.03),
                         make_spec(get(name), "x", truth)], seconds=seconds, seed=seed)
    wins = windows(series, 1.0)
    spread = channel_spread(series, wins)
    # the model as the previous step of --auto left it: Stribeck fitted alone
    refit = (_stribeck(0.97, 0.034),)
    model = workbench.base_model(series).with_effects(refit)
    group = [_scored(label, *values) for label, values in starts.items()]
    sse = dg._whole_fits(series, model, refit, group, wins, spread)
    by_label = {item.spec.label: sse[id(item)].sum() for item in group}
    other = next(label for label in by_label if label != hidden_label)
    assert by_label[hidden_label] < 0.9 * by_label[other], by_label
