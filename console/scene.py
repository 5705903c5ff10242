"""The 3D crane drawing: tower, slewing jib, trolley, cable and swinging load, from telemetry.

World frame: z up, the tower's axis at the origin, γ = 0 along +x, γ counter-clockwise seen
from above. The jib frame turns with γ about z at the jib's height; in it the trolley sits at
(x, 0, 0) and the load at (x − L sinφ cosθ, L sinθ, −L cosφ cosθ), the swing convention of
docs/formats.md §2 (φ > 0: the load trails toward −x; θ > 0: displaced toward +γ).
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np

TOWER_COLOR = (230, 180, 40)
JIB_COLOR = (230, 180, 40)
TROLLEY_COLOR = (60, 90, 160)
CABLE_COLOR = (40, 40, 40)
LOAD_COLOR = (200, 60, 50)
REFERENCE_COLOR = (60, 170, 90)
TRAIL_COLOR = (200, 120, 110)


@dataclasses.dataclass(frozen=True)
class CraneDimensions:
    """Sizes of the drawing [m]: what the model does not fix is chosen to look like a lab crane."""

    tower_height: float
    jib_length: float
    counter_jib: float = 0.35

    @classmethod
    def for_crane(cls, cable_length_m: float, x_max_m: float) -> "CraneDimensions":
        # Tall enough that the nominal load hangs clear of the floor, long enough for the travel.
        return cls(tower_height=cable_length_m + 0.45, jib_length=x_max_m + 0.15)


def slew_quaternion(gamma: float) -> np.ndarray:
    """The jib frame's orientation (w, x, y, z): a turn of γ about +z."""
    return np.array([math.cos(gamma / 2), 0.0, 0.0, math.sin(gamma / 2)])


def load_in_jib(x: float, phi: float, theta: float, L: float) -> np.ndarray:
    """The load's position in the jib frame (origin on the tower axis at the jib's height)."""
    return np.array([x - L * math.sin(phi) * math.cos(theta),
                     L * math.sin(theta),
                     -L * math.cos(phi) * math.cos(theta)])


def jib_to_world(point: np.ndarray, gamma: float, height: float) -> np.ndarray:
    c, s = math.cos(gamma), math.sin(gamma)
    return np.array([c * point[0] - s * point[1], s * point[0] + c * point[1],
                     point[2] + height])


def trolley_world(x: float, gamma: float, height: float) -> np.ndarray:
    return jib_to_world(np.array([x, 0.0, 0.0]), gamma, height)


def load_world(x: float, gamma: float, phi: float, theta: float, L: float,
               height: float) -> np.ndarray:
    return jib_to_world(load_in_jib(x, phi, theta, L), gamma, height)


class CraneScene:
    """The crane's scene nodes on a viser scene; `update(frame)` moves them to a telemetry frame."""

    def __init__(self, scene, dims: CraneDimensions, trail_points: int = 90) -> None:
        self.scene, self.dims = scene, dims
        self.trail: collections.deque[np.ndarray] = collections.deque(maxlen=trail_points)
        self._build()

    def _build(self) -> None:
        s, d = self.scene, self.dims
        s.set_up_direction("+z")
        s.add_grid("/floor", width=4.0, height=4.0, cell_size=0.25, section_size=1.0)
        s.add_box("/tower", color=TOWER_COLOR, dimensions=(0.08, 0.08, d.tower_height),
                  position=(0.0, 0.0, d.tower_height / 2))
        self.jib = s.add_frame("/jib", show_axes=False, position=(0.0, 0.0, d.tower_height))
        span = d.jib_length + d.counter_jib
        s.add_box("/jib/beam", color=JIB_COLOR, dimensions=(span, 0.05, 0.05),
                  position=((d.jib_length - d.counter_jib) / 2, 0.0, 0.05))
        s.add_box("/jib/counterweight", color=(120, 120, 120), dimensions=(0.12, 0.14, 0.12),
                  position=(-d.counter_jib + 0.06, 0.0, 0.0))
        self.trolley = s.add_box("/jib/trolley", color=TROLLEY_COLOR,
                                 dimensions=(0.10, 0.09, 0.04), position=(0.0, 0.0, 0.0))
        self.reference = s.add_box("/jib/reference", color=REFERENCE_COLOR, opacity=0.5,
                                   dimensions=(0.02, 0.12, 0.10), position=(0.0, 0.0, 0.05),
                                   visible=False)
        self.cable = s.add_line_segments("/jib/cable", np.zeros((1, 2, 3)), CABLE_COLOR,
                                         thickness=3.0, thickness_units="screen")
        self.load = s.add_icosphere("/jib/load", radius=0.04, color=LOAD_COLOR)
        self.trail_line = s.add_line_segments("/trail", np.zeros((1, 2, 3)), TRAIL_COLOR,
                                              thickness=2.0, thickness_units="screen")

    def update(self, frame: dict) -> None:
        """Pose every moving part as in `frame` (a telemetry frame: x, gamma, phi, theta, L)."""
        x, gamma = frame["x"], frame["gamma"]
        phi, theta, L = frame["phi"], frame["theta"], frame.get("L") or 0.0
        load = load_in_jib(x, phi, theta, L)
        self.jib.wxyz = slew_quaternion(gamma)
        self.trolley.position = (x, 0.0, 0.0)
        self.cable.points = np.array([[[x, 0.0, 0.0], load]])
        self.load.position = load
        x_ref = frame.get("x_ref")
        self.reference.visible = x_ref is not None
        if x_ref is not None:
            self.reference.position = (x_ref, 0.0, 0.05)
        self.trail.append(jib_to_world(load, gamma, self.dims.tower_height))
        if len(self.trail) >= 2:
            points = np.array(self.trail)
            self.trail_line.points = np.stack([points[:-1], points[1:]], axis=1)
