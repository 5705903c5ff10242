"""A crane model: the base rigid-body crane of a parameter file plus a list of effects."""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

from antiswing.config import CraneConfig
from antiswing.sim import layout as ix
from antiswing.sim.effects import EffectSpec, specs_from_config


@dataclasses.dataclass(frozen=True)
class CraneModel:
    """What the simulator and the workbench need of a model, built from config + effects."""

    config: CraneConfig
    effects: tuple[EffectSpec, ...] = ()

    @classmethod
    def from_config(cls, config: CraneConfig, extra: Sequence[EffectSpec] = ()) -> "CraneModel":
        """The config's own `effects` section plus any extra effects."""
        return cls(config, tuple(specs_from_config(config.effects)) + tuple(extra))

    @property
    def labels(self) -> list[str]:
        return [spec.label for spec in self.effects]

    def params(self) -> np.ndarray:
        """The kernel parameter vector with every effect applied in order."""
        p = ix.base_params(self.config)
        for spec in self.effects:
            spec.effect.apply(p, spec.axis, spec.values)
        return p

    def initial_state(self, **positions: float) -> np.ndarray:
        """State at rest with the nominal cable length, then effects' state changes."""
        state = ix.initial_state(self.config.crane.cable_length_m, **positions)
        for spec in self.effects:
            spec.effect.adjust_state(state, spec.axis, spec.values)
        return state

    def measure(self, channels: np.ndarray) -> np.ndarray:
        """Apply measurement-path effects (offsets) to an (N, 4) array of x, γ, φ, θ."""
        measured = np.array(channels, dtype=float)
        for spec in self.effects:
            spec.effect.adjust_measurement(measured, spec.axis, spec.values)
        return measured

    def with_effects(self, extra: Sequence[EffectSpec]) -> "CraneModel":
        return dataclasses.replace(self, effects=self.effects + tuple(extra))
