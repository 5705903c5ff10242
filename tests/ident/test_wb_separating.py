"""The experiment a diagnosis names for two look-alikes tells them apart better than a plain
identification run of the same drive and length.

For each pair, the simulated crane with one of them hidden is run twice under the
identification PD, both times as the daemon would run it (the reference scaled by
control/swing_margin): on the paper's excitation (39), the plain run the console's button
started before, and on the excitation evidence.separating_request names. On each recording
both effects are cross-validated as the diagnose does; the discrimination is the held-out
normalised error of the wrong effect over that of the hidden one (1: look-alikes).
"""

import numpy as np
import pytest

from antiswing.config import default_config
from antiswing.control import closed_loop, swing_margin
from antiswing.control.excitation import Excitation, IdentificationPD, shaped
from antiswing.daemon import schemas
from antiswing.ident import diagnose as dg
from antiswing.ident import evidence
from antiswing.ident.objective import channel_spread
from antiswing.ident.predict import windows
from antiswing.ident.series import from_columns
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.effects import parse_effects
from antiswing.sim.sensors import Sensors

CONFIG = default_config()
CRANE = CONFIG.crane
MID = 0.625            # mid-travel of the default soft limits, where a run starts
SECONDS = 12.0


def record(motion, hidden, seconds: float = SECONDS) -> object:
    sensors = Sensors("realistic", noise_counts=0.3, seed=1, random_phase=True)
    run = closed_loop.run(CraneModel.from_config(CONFIG, hidden), IdentificationPD(CONFIG),
                          motion, seconds, sensors=sensors, start={"x": MID})
    return from_columns(run.columns(cable_length=False), CONFIG, source="synthetic")


def discrimination(series, truth, rival) -> float:
    base = CraneModel.from_config(CONFIG)
    wins = windows(series)
    spread = channel_spread(series, wins)
    base_sse, _ = dg.base_scores(series, base, wins, spread)
    truth_sse, rival_sse = (dg.cross_validate(series, base, (spec,), wins, spread,
                                              base_sse).held_out_sse.sum()
                            for spec in (truth, rival))
    return float(np.sqrt(rival_sse / truth_sse))


def designed(motion):
    design = swing_margin.design(motion, CRANE, CONFIG.limits.swing_max_rad)
    assert design.predicted_peak_rad <= swing_margin.SWING_FRACTION * \
        CONFIG.limits.swing_max_rad + 1e-9
    return design.motion


@pytest.mark.parametrize("hidden, rival, plain_at_most, separating_at_least", [
    # measured 2026-12-21: plain 1.24, separating 12.6 (slow passes at 0.02 and 0.04 m/s)
    ("stiction:x", "stribeck_friction:x", 1.5, 3.0),
    # plain 3.1, separating 35 (reference steps)
    ("motor_lag:x", "input_delay:x", 4.0, 10.0),
])
def test_the_named_excitation_separates_the_pair_better_than_a_plain_run(
        hidden, rival, plain_at_most, separating_at_least):
    truth, other = parse_effects(hidden)[0], parse_effects(rival)[0]
    request = evidence.separating_request(truth.label, other.label)
    schemas.IdentifyBody.model_validate(request)           # the daemon accepts it as it is
    assert request["excitation"]["shape"] != "paper"
    hidden_specs = (truth,)
    plain = discrimination(record(designed(Excitation(MID, 0.0, SECONDS, ("x",))),
                                  hidden_specs), truth, other)
    motion = shaped(request["excitation"], request["axes"][0], MID, 0.0, SECONDS, CRANE)
    lo, hi, _, _ = motion.extent()
    assert CONFIG.limits.x_min_m <= lo and hi <= CONFIG.limits.x_max_m
    separating = discrimination(record(designed(motion), hidden_specs), truth, other)
    assert plain < plain_at_most < separating_at_least < separating, (plain, separating)


def test_each_pair_with_a_shape_names_a_request_the_daemon_accepts():
    fitted = {"stribeck_friction:gamma": {"stribeck_speed": 0.08}}
    for pair in evidence._EXPERIMENTS:
        names = sorted(pair)
        axis = "gamma" if "backlash" in pair else "x"
        request = evidence.separating_request(f"{names[0]}:{axis}", f"{names[1]}:{axis}",
                                              fitted)
        schemas.IdentifyBody.model_validate(request)
    passes = evidence.separating_request("stiction:gamma", "stribeck_friction:gamma", fitted)
    assert passes["excitation"]["speeds"] == [0.04, 0.08, 0.16, 0.32]   # 0.5-4× the fitted
    assert evidence.separating_request("a:x", "b:x") == {"axes": ["x"]}
