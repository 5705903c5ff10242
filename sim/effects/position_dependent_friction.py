"""Position-dependent friction: extra friction at a tight spot along the travel (wear, a kink)."""

from antiswing.sim import layout as ix
from antiswing.sim.effects.base import Effect, Param


class PositionDependentFriction(Effect):
    name = "position_dependent_friction"
    axes = ("x", "gamma")
    physics = ("friction varies along the travel: a Gaussian bump of extra Coulomb friction "
               "of height a at position p0 and width w")
    params = (
        Param("bump_v", "V", -5.0, 10.0, 0.0, {"x": 1.0, "gamma": 0.8}, "extra friction at the spot"),
        Param("position", "m or rad", -10.0, 10.0, 0.5, {"x": 0.55, "gamma": 0.3},
              "where along the travel"),
        Param("width", "m or rad", 0.01, 10.0, 0.2, {"x": 0.12, "gamma": 0.4}, "how wide"),
    )

    def apply(self, p, axis, values):
        k = ix.friction_block(axis)
        p[k + ix.F_BUMP] = values["bump_v"]
        p[k + ix.F_BUMP_AT] = values["position"]
        p[k + ix.F_BUMP_W] = values["width"]


EFFECT = PositionDependentFriction()
