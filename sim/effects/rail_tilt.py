"""Rail tilt: the jib is not level, so gravity pulls the trolley along it with a constant force."""

from antiswing.sim import layout as ix
from antiswing.sim.effects.base import Effect, Param


class RailTilt(Effect):
    name = "rail_tilt"
    axes = ("x",)
    physics = ("the jib is tilted by a small angle α: trolley and load feel a constant "
               "gravity component along the rail whatever the speed, and the load's rest "
               "angle relative to the trolley shifts by α")
    params = (
        Param("tilt_rad", "rad", -0.2, 0.2, 0.0, 0.03, "tilt, positive when the tip is lower"),
    )

    def apply(self, p, axis, values):
        # the kernel tilts gravity by RAIL_TILT toward −x for every body: a lowered tip pulls +x
        p[ix.RAIL_TILT] = -values["tilt_rad"]


EFFECT = RailTilt()
