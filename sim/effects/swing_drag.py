"""Quadratic aerodynamic drag on the load's swing."""

from antiswing.sim import layout as ix
from antiswing.sim.effects._axis_slots import SlotEffect
from antiswing.sim.effects.base import Param


class SwingDrag(SlotEffect):
    name = "swing_drag"
    axes = ("phi", "theta")
    physics = ("drag grows with the square of the swing rate (−m L² k |ω| ω): large swings "
               "decay fast, small ones hardly at all")
    params = (Param("drag_per_rad", "1/rad", 0.0, 20.0, 0.0, 0.6, "k"),)
    slots = {"phi": ix.SWING_DRAG_PHI, "theta": ix.SWING_DRAG_THETA}


EFFECT = SwingDrag()
