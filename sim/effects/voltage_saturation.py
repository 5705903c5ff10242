"""The amplifier clips the drive voltage below the commanded one."""

from antiswing.sim import layout as ix
from antiswing.sim.effects._axis_slots import SlotEffect
from antiswing.sim.effects.base import Param


class VoltageSaturation(SlotEffect):
    name = "voltage_saturation"
    axes = ("x", "gamma")
    physics = ("large commands are clipped: above a level the drive's push stops growing "
               "with the voltage")
    params = (Param("level_v", "V", 0.1, 100.0, 10.0, {"x": 2.5, "gamma": 2.0},
                    "largest voltage the amplifier delivers"),)
    slots = {"x": ix.SAT_X, "gamma": ix.SAT_G}


EFFECT = VoltageSaturation()
