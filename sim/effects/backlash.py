"""Backlash: a dead band in the slewing gear that the motor must cross before the jib follows."""

from antiswing.sim import layout as ix
from antiswing.sim.effects.base import Effect, Param

# The motor side's inertia seen at the jib, as a fraction of J₀: a brushless servo behind a
# 45:1 table is small next to the jib, so crossing the dead band takes milliseconds to tens of
# milliseconds. Not fitted: on closed-loop data it trades off against the dead band's width.
MOTOR_INERTIA_RATIO = 0.05


class Backlash(Effect):
    name = "backlash"
    axes = ("gamma",)
    physics = ("the slewing gear has play: when the drive reverses, the motor turns freely "
               "through the dead band and the jib feels no drive torque until the far flank "
               "is reached")
    params = (Param("dead_band_rad", "rad", 0.0, 0.2, 0.0, 0.01,
                    "total play of the gear, seen at the jib"),)

    def apply(self, p, axis, values):
        p[ix.BACKLASH_G] = 0.5 * values["dead_band_rad"]
        p[ix.GEAR_INERTIA_G] = MOTOR_INERTIA_RATIO


EFFECT = Backlash()
