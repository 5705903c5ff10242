"""Synthetic lab recordings with hidden effects, made once per test session."""

from __future__ import annotations

import pytest

from antiswing.config import default_config
from antiswing.ident import synth


@pytest.fixture(scope="session")
def config():
    return default_config()


@pytest.fixture(scope="session")
def recordings(config):
    """make(hidden specs, seconds, seed, compensate) -> Series, cached for the session."""
    cache = {}

    def make(hidden=(), seconds=30.0, seed=3, compensate=True):
        key = (tuple((s.label, tuple(sorted(s.values.items()))) for s in hidden), seconds,
               seed, compensate)
        if key not in cache:
            cache[key] = synth.generate_series(config, hidden, seconds=seconds, seed=seed,
                                               compensate=compensate)
        return cache[key]

    return make


@pytest.fixture(scope="session")
def clean(recordings):
    """A recording of the plain crane: the model under test is complete."""
    return recordings()
