"""Shared shape of effects that set one kernel slot per axis from one parameter."""

from antiswing.sim.effects.base import Effect


class SlotEffect(Effect):
    """An effect whose single parameter goes into one kernel slot chosen by axis."""

    slots: dict = {}

    def apply(self, p, axis, values):
        (value,) = values.values()
        p[self.slots[axis]] = value
