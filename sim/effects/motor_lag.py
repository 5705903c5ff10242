"""First-order lag of the drive: the applied voltage follows the command with a time constant."""

from antiswing.sim import layout as ix
from antiswing.sim.effects._axis_slots import SlotEffect
from antiswing.sim.effects.base import Param


class MotorLag(SlotEffect):
    name = "motor_lag"
    axes = ("x", "gamma")
    physics = ("the amplifier and motor respond to a step with a first-order lag τ: "
               "acceleration rises over τ instead of at once")
    params = (Param("tau_s", "s", 0.0, 1.0, 0.01, 0.05, "time constant"),)
    slots = {"x": ix.LAG_X, "gamma": ix.LAG_G}


EFFECT = MotorLag()
