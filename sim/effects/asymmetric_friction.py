"""Direction-dependent Coulomb and viscous friction, eq. (18): levels differ by motion direction."""

from antiswing.sim import layout as ix
from antiswing.sim.effects.base import Effect, Param


class AsymmetricFriction(Effect):
    name = "asymmetric_friction"
    axes = ("x", "gamma")
    physics = ("friction depends on the direction of motion: c± = c ± Δc, b± = b ± Δb "
               "(positive Δ: more friction moving toward +)")
    params = (
        Param("delta_coulomb_v", "V", -5.0, 5.0, 0.0, {"x": -0.3, "gamma": 0.25},
              "half the difference of the Coulomb levels, + minus -"),
        Param("delta_viscous_vs", "V s/m or V s/rad", -10.0, 10.0, 0.0,
              {"x": -1.5, "gamma": 0.05}, "half the difference of the viscous coefficients"),
    )

    def apply(self, p, axis, values):
        k = ix.friction_block(axis)
        dc, db = values["delta_coulomb_v"], values["delta_viscous_vs"]
        for level, breakaway, sign in ((ix.F_CP, ix.F_SP, 1.0), (ix.F_CN, ix.F_SN, -1.0)):
            p[k + level] = max(p[k + level] + sign * dc, 0.0)
            p[k + breakaway] = max(p[k + breakaway] + sign * dc, 0.0)
        p[k + ix.F_BP] = max(p[k + ix.F_BP] + db, 0.0)
        p[k + ix.F_BN] = max(p[k + ix.F_BN] - db, 0.0)


EFFECT = AsymmetricFriction()
