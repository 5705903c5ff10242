"""A constant bias in a measured channel (e.g. incremental-encoder initialisation)."""

from antiswing.sim.effects.base import CHANNELS, Effect, Param


class SensorOffset(Effect):
    name = "sensor_offset"
    axes = CHANNELS
    physics = ("the measurement is shifted by a constant: the model's rest position and the "
               "measured one differ by the same amount all the time")
    params = (Param("offset", "m or rad", -1.0, 1.0, 0.0,
                    {"x": 0.004, "gamma": 0.01, "phi": 0.006, "theta": -0.006}, "bias"),)

    def adjust_measurement(self, measured, axis, values):
        measured[..., CHANNELS.index(axis)] += values["offset"]


EFFECT = SensorOffset()
