"""Stiction, eqs. (19)-(20): a breakaway level above Coulomb inside the zero-velocity band."""

from antiswing.sim import layout as ix
from antiswing.sim.effects.base import Effect, Param


class Stiction(Effect):
    name = "stiction"
    axes = ("x", "gamma")
    physics = ("at rest the drive holds until the push exceeds a breakaway level above "
               "Coulomb friction; once moving, friction drops to Coulomb at once")
    params = (
        Param("excess_v", "V", 0.0, 10.0, 0.0, {"x": 0.6, "gamma": 0.5},
              "breakaway level minus Coulomb level"),
    )

    def apply(self, p, axis, values):
        k = ix.friction_block(axis)
        p[k + ix.F_SP] = p[k + ix.F_CP] + values["excess_v"]
        p[k + ix.F_SN] = p[k + ix.F_CN] + values["excess_v"]


EFFECT = Stiction()
