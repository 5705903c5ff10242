"""The real cable length differs from the nominal one in the parameter file."""

from antiswing.sim import layout as ix
from antiswing.sim.effects.base import Effect, Param


class CableLength(Effect):
    name = "cable_length"
    axes = ()
    physics = ("the swing period differs from 2π√(L/g) of the nominal length: the load "
               "hangs lower or higher than the parameter file says")
    params = (Param("delta_m", "m", -1.0, 1.0, 0.0, 0.06, "real minus nominal length"),)

    def adjust_state(self, state, axis, values):
        state[ix.L] += values["delta_m"]


EFFECT = CableLength()
