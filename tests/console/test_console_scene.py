"""The crane drawing's geometry against facts that do not come from the drawing code."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from antiswing.console.scene import (CraneDimensions, CraneScene, jib_to_world, load_in_jib,
                                     load_world, slew_quaternion, trolley_world)

H = 1.35
angles = st.floats(-1.2, 1.2)
slews = st.floats(-2 * math.pi, 2 * math.pi)
radii = st.floats(0.05, 1.5)
lengths = st.floats(0.1, 3.0)


@given(x=radii, gamma=slews, L=lengths)
def test_at_zero_swing_the_load_hangs_straight_down_by_the_cable_length(x, gamma, L):
    below = load_world(x, gamma, 0.0, 0.0, L, H) - trolley_world(x, gamma, H)
    np.testing.assert_allclose(below, [0.0, 0.0, -L], atol=1e-12)


@given(x=radii, gamma=slews)
def test_the_trolley_sits_at_radius_x_on_the_jib_direction(x, gamma):
    px, py, pz = trolley_world(x, gamma, H)
    assert math.hypot(px, py) == pytest.approx(x, rel=1e-12)
    # polar angle of the trolley equals γ (mod 2π)
    assert math.remainder(math.atan2(py, px) - gamma, 2 * math.pi) == pytest.approx(0, abs=1e-9)
    assert pz == H


@given(x=radii, gamma=slews, phi=angles, theta=angles, L=lengths)
def test_the_cable_keeps_its_length_at_any_swing(x, gamma, phi, theta, L):
    cable = load_world(x, gamma, phi, theta, L, H) - trolley_world(x, gamma, H)
    assert np.linalg.norm(cable) == pytest.approx(L, rel=1e-12)
    assert cable[2] <= 1e-12   # a hanging load is never above its trolley


@settings(max_examples=50)
@given(gamma=slews, p=st.lists(st.floats(-2, 2), min_size=3, max_size=3))
def test_the_jib_quaternion_is_the_turn_the_positions_use(gamma, p):
    w, qx, qy, qz = slew_quaternion(gamma)
    turned = Rotation.from_quat([qx, qy, qz, w]).apply(p) + [0.0, 0.0, H]   # scipy: x, y, z, w
    np.testing.assert_allclose(turned, jib_to_world(np.array(p), gamma, H), atol=1e-12)


def test_swing_signs_follow_the_papers_convention():
    x, gamma, L = 0.8, 0.6, 0.9
    # φ > 0: the load trails toward −x, i.e. toward the tower (smaller radius)
    load = load_world(x, gamma, 0.1, 0.0, L, H)
    assert math.hypot(load[0], load[1]) < x
    # θ > 0: displaced in the +γ direction (counter-clockwise seen from above)
    load = load_world(x, gamma, 0.0, 0.1, L, H)
    assert math.atan2(load[1], load[0]) > gamma
    # small swing: horizontal offset in the jib frame is L·(−φ, θ) to first order
    offset = load_in_jib(x, 0.01, -0.02, L)[:2] - [x, 0.0]
    np.testing.assert_allclose(offset, [-L * 0.01, -L * 0.02], rtol=1e-3)


def test_drawing_sizes_leave_the_load_clear_of_the_floor_and_the_travel_on_the_jib():
    dims = CraneDimensions.for_crane(cable_length_m=0.9, x_max_m=1.2)
    assert dims.tower_height > 0.9 and dims.jib_length > 1.2


def test_scene_nodes_follow_a_telemetry_frame():
    viser = pytest.importorskip("viser")
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene = CraneScene(server.scene, CraneDimensions.for_crane(0.9, 1.2))
        frame = {"x": 0.7, "gamma": 1.1, "phi": 0.05, "theta": -0.03, "L": 0.9, "x_ref": 0.75}
        scene.update(frame)
        # Compose the scene tree by hand: world = jib pose ∘ node position.
        w, qx, qy, qz = scene.jib.wxyz
        turn = Rotation.from_quat([qx, qy, qz, w])
        trolley = turn.apply(scene.trolley.position) + scene.jib.position
        load = turn.apply(scene.load.position) + scene.jib.position
        np.testing.assert_allclose(trolley, trolley_world(0.7, 1.1, scene.dims.tower_height))
        np.testing.assert_allclose(load, load_world(0.7, 1.1, 0.05, -0.03, 0.9,
                                                    scene.dims.tower_height), atol=1e-6)
        np.testing.assert_allclose(scene.cable.points[0], [scene.trolley.position,
                                                           scene.load.position], atol=1e-6)
        assert scene.reference.visible and scene.reference.position[0] == pytest.approx(0.75)
        scene.update({**frame, "x_ref": None})
        assert not scene.reference.visible
    finally:
        server.stop()
