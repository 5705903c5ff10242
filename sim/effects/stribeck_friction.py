"""Stribeck friction: friction falls from a static level to Coulomb as speed rises."""

from antiswing.sim import layout as ix
from antiswing.sim.effects.base import Effect, Param


class StribeckFriction(Effect):
    name = "stribeck_friction"
    axes = ("x", "gamma")
    physics = ("friction is highest just above zero speed and falls to the Coulomb level "
               "over a characteristic speed: Ff = c + Δs·exp(−(v/vs)²) + b v")
    params = (
        Param("static_excess_v", "V", 0.0, 10.0, 0.0, {"x": 0.8, "gamma": 0.6},
              "static level minus Coulomb level"),
        Param("stribeck_speed", "m/s or rad/s", 1e-4, 2.0, 0.05, {"x": 0.04, "gamma": 0.1},
              "speed over which friction falls"),
    )

    def apply(self, p, axis, values):
        k = ix.friction_block(axis)
        p[k + ix.F_STRIBECK] = values["static_excess_v"]
        p[k + ix.F_VSTRIBECK] = values["stribeck_speed"]


EFFECT = StribeckFriction()
