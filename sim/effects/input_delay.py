"""Transport delay between the commanded voltage and the drive's action."""

from antiswing.sim import layout as ix
from antiswing.sim.effects._axis_slots import SlotEffect
from antiswing.sim.effects.base import Param


class InputDelay(SlotEffect):
    name = "input_delay"
    axes = ("x", "gamma")
    physics = ("the drive acts on the command of a moment ago: motion lags the voltage by a "
               "fixed time (resolved to the integrator's sub-step, 5 ms)")
    params = (Param("delay_s", "s", 0.0, 0.5, 0.0, 0.03, "transport delay"),)
    slots = {"x": ix.DELAY_X, "gamma": ix.DELAY_G}


EFFECT = InputDelay()
