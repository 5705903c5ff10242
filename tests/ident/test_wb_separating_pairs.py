"""The look-alike pairs beyond friction against speed and a lag against a delay: the experiment
evidence.separating_request names tells each apart, with either of the pair hidden.

Measured as tests/ident/test_wb_separating.py measures (the daemon's swing margin applied, both
effects cross-validated as the diagnose does, the wrong one's held-out error over the hidden
one's): on the 12 s runs used there, the swing decays on their own 17.6 s (large swing first,
then a small one). Where the paper's excitation already tells the pair apart (a tilt against
direction-dependent friction: 11.6× and 31×), only the named run is checked, and with the
tilt hidden only (the other way: 38× named).
"""

import pytest
from test_wb_separating import MID, SECONDS, designed, discrimination, record

from antiswing.config import default_config
from antiswing.control.excitation import Excitation, shaped
from antiswing.daemon import schemas
from antiswing.ident import evidence, workbench
from antiswing.sim.effects import parse_effects

CONFIG = default_config()


def separation(hidden: str, rival: str, plain: bool) -> tuple[float | None, float]:
    """(plain run's, named run's) discrimination with `hidden` in the simulated crane."""
    truth, other = parse_effects(hidden)[0], parse_effects(rival)[0]
    request = evidence.separating_request(truth.label, other.label)
    schemas.IdentifyBody.model_validate(request)
    axis = request["axes"][0]
    # a swing decay's large swing comes first and its small one last: the whole of it
    own = request["excitation"]["shape"] == "swing_decay"
    motion = shaped(request["excitation"], axis, MID, 0.0, None if own else SECONDS,
                    CONFIG.crane)
    seconds = motion.duration
    named = discrimination(record(designed(motion), (truth,), seconds), truth, other)
    if not plain:
        return None, named
    paper = designed(Excitation(MID, 0.0, seconds, (axis,)))
    return discrimination(record(paper, (truth,), seconds), truth, other), named


# measured 2026-12-21 (plain, named): see docs/workbench.md "look-alikes"
@pytest.mark.parametrize("hidden, rival, plain_at_most, named_at_least", [
    ("rail_tilt:x", "asymmetric_friction:x", None, 10.0),           # named 27.7
    ("backlash:gamma", "input_delay:gamma", 2.0, 4.0),              # 1.51 -> 8.5
    ("input_delay:gamma", "backlash:gamma", None, 5.0),             # named 14.5
    ("cable_length", "sensor_offset:phi", None, 2.5),               # named 3.5
    ("sensor_offset:phi", "cable_length", None, 4.0),               # named 8.2
    ("swing_drag:phi", "swing_damping:phi", 1.2, 1.3),              # 1.07 -> 1.50
])
def test_the_named_excitation_tells_the_pair_apart(hidden, rival, plain_at_most,
                                                   named_at_least):
    plain, named = separation(hidden, rival, plain_at_most is not None)
    assert named > named_at_least, (plain, named)
    if plain_at_most is not None:
        assert plain < plain_at_most, (plain, named)


def test_swing_damping_hidden_is_named_alone_by_the_diagnosis_of_the_named_run():
    """With damping hidden the whole-recording measure above is weak (1.03 plain, 1.08 named:
    the jib's and θ's noise on a trolley-only run scores the same for both), but the diagnosis
    of the named run, what the console runs when it ends, names the damping and neither
    names the drag nor calls it a look-alike (measured: damping 52 %, drag 48 % not
    significant; with drag hidden, drag 73 %, damping 59 % not significant)."""
    truth = parse_effects("swing_damping:phi")[0]
    request = evidence.separating_request(truth.label, "swing_drag:phi")
    motion = shaped(request["excitation"], "x", MID, 0.0, None, CONFIG.crane)
    doc = workbench.diagnose(record(designed(motion), (truth,), motion.duration))
    assert doc["missing"] == ["swing_damping:phi"], doc["verdict"]
    assert not doc["candidates"][0].get("lookalikes"), doc["candidates"][0]
