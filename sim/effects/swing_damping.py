"""Linear viscous damping of the swing (air, cable bending, pivot friction)."""

from antiswing.sim import layout as ix
from antiswing.sim.effects._axis_slots import SlotEffect
from antiswing.sim.effects.base import Param


class SwingDamping(SlotEffect):
    name = "swing_damping"
    axes = ("phi", "theta")
    physics = ("a free swing decays exponentially: a torque −m L² c ω opposes the swing rate, "
               "so the amplitude falls by e^(−c t / 2)")
    params = (Param("damping_per_s", "1/s", 0.0, 5.0, 0.0, 0.08, "c: twice the decay rate"),)
    slots = {"phi": ix.SWING_DAMP_PHI, "theta": ix.SWING_DAMP_THETA}


EFFECT = SwingDamping()
