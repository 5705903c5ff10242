"""The simulated driver: causal stepping, encoder quantisation, watchdog, link loss."""

import asyncio

import numpy as np
import pytest

from antiswing.config import default_config
from antiswing.drivers.base import DriverState, Status
from antiswing.drivers.sim import SimDriver
from antiswing.errors import DriverError
from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.plant import as_inputs, simulate
from antiswing.sim.sensors import encoder_resolutions


def run(coro):
    return asyncio.run(coro)


async def opened(**kw):
    d = SimDriver(default_config(), **kw)
    await d.open()
    await d.enable()
    return d


def test_each_read_advances_one_step_holding_the_last_command():
    """Reading k times with commands u_0 … u_{k-2} gives the plant's state at k·dt under a
    zero-order hold: the same as simulating the input sequence open-loop."""
    commands = [(3.0, 1.0)] * 20 + [(-2.0, 0.5)] * 20

    async def scenario():
        d = await opened(sensors="ideal", start={"x": 0.4})
        samples = [await d.read()]
        for u in commands:
            await d.write(*u)
            samples.append(await d.read())
        return samples

    samples = run(scenario())
    model = CraneModel.from_config(default_config())
    ux, ug = np.array(commands).T
    states = simulate(model.params(), model.initial_state(x=0.4), as_inputs(ux, ug))
    assert [s.t for s in samples] == pytest.approx(np.arange(len(samples)) * 0.01)
    np.testing.assert_allclose([s.x for s in samples], states[:, ix.X], atol=1e-12)
    np.testing.assert_allclose([s.gamma for s in samples], states[:, ix.GAMMA], atol=1e-12)
    assert samples[-1].x > 0.4  # 3 V beats 0.9 V of Coulomb friction: the trolley moved out


def test_realistic_sensors_report_whole_encoder_counts():
    async def scenario():
        d = await opened(sensors="realistic", start={"x": 0.4, "phi": 0.05})
        for _ in range(30):
            await d.write(4.0, 2.0)
            sample = await d.read()
        return sample

    sample = run(scenario())
    res = encoder_resolutions()
    for name in ("x", "gamma", "phi"):
        counts = getattr(sample, name) / res[name]
        assert counts == pytest.approx(round(counts), abs=1e-6), name


def test_watchdog_zeroes_a_command_that_is_not_renewed():
    async def scenario():
        d = await opened(sensors="ideal", watchdog_s=0.05)
        await d.write(5.0, 0.0)
        flags, speeds = [], []
        for _ in range(15):
            flags.append((await d.read()).flags)
            speeds.append(d.true_state[ix.XD])
        return flags, speeds

    flags, speeds = run(scenario())
    assert Status.WATCHDOG not in flags[3]
    assert Status.WATCHDOG in flags[-1]
    # 5 V accelerates the trolley for the 5 watchdog steps; then friction alone slows it.
    assert int(np.argmax(speeds)) == 5
    assert speeds[-1] < 0.5 * speeds[5]


def test_cut_link_faults_the_driver():
    async def scenario():
        d = await opened()
        d.cut_link()
        with pytest.raises(DriverError, match="link lost"):
            await d.read()
        return d

    assert run(scenario()).state is DriverState.FAULT


def test_reconfigure_changes_cable_length_at_once():
    async def scenario():
        d = await opened(sensors="ideal")
        d.reconfigure(default_config().replace_crane(cable_length_m=0.5))
        return await d.read()

    assert run(scenario()).L == 0.5
