"""The driver lifecycle and registry, on a minimal in-memory driver."""

import asyncio

import pytest

from antiswing.drivers.base import Driver, DriverState, Sample, Status, driver_class, names
from antiswing.drivers.sim import SimDriver
from antiswing.errors import DriverError


class MemoryDriver(Driver):
    """A driver whose link can be made to fail with an OSError, as a serial port would."""

    name = "memory"

    def __init__(self):
        super().__init__()
        self.written, self.stops, self.broken = [], 0, False

    async def _open(self):
        pass

    async def _close(self):
        pass

    async def _safe_stop(self):
        self.stops += 1
        self.written.append((0.0, 0.0))

    async def _read(self):
        if self.broken:
            raise OSError(5, "Input/output error")
        return Sample(0.0, 0.1, 0.0, 0.0, 0.0, 0.9, self.status())

    async def _write(self, u_x, u_gamma):
        self.written.append((u_x, u_gamma))


def run(coro):
    return asyncio.run(coro)


def test_lifecycle_closed_open_enabled_and_back():
    async def scenario():
        d = MemoryDriver()
        assert d.state is DriverState.CLOSED
        await d.open()
        assert d.state is DriverState.OPEN
        assert (await d.read()).flags == Status.LINK_OK
        await d.enable()
        await d.write(1.0, -1.0)
        assert (await d.read()).flags == Status.LINK_OK | Status.ENABLED
        await d.disable()
        assert d.state is DriverState.OPEN and d.written[-1] == (0.0, 0.0)
        await d.close()
        assert d.state is DriverState.CLOSED
    run(scenario())


def test_write_refused_unless_enabled_and_for_non_finite_values():
    async def scenario():
        d = MemoryDriver()
        await d.open()
        with pytest.raises(DriverError, match="cannot write while open"):
            await d.write(1.0, 0.0)
        await d.enable()
        with pytest.raises(DriverError, match="non-finite"):
            await d.write(float("nan"), 0.0)
        assert d.written == []
    run(scenario())


def test_read_before_open_is_refused():
    with pytest.raises(DriverError, match="cannot read while closed"):
        run(MemoryDriver().read())


def test_low_level_error_becomes_driver_error_and_latches_fault():
    async def scenario():
        d = MemoryDriver()
        await d.open()
        await d.enable()
        d.broken = True
        with pytest.raises(DriverError, match="Input/output error"):
            await d.read()
        assert d.state is DriverState.FAULT and "Input/output" in d.fault_reason
        with pytest.raises(DriverError, match="fault"):
            await d.write(0.0, 0.0)
        await d.safe_stop()          # still allowed, and does not clear the fault
        assert d.state is DriverState.FAULT and d.stops == 1
        d.broken = False
        await d.reset_fault()
        assert d.state is DriverState.OPEN
    run(scenario())


def test_registry_names_and_errors():
    assert "sim" in names() and "serial" in names()
    assert driver_class("sim") is SimDriver
    with pytest.raises(DriverError, match="unknown driver 'usb'.*sim"):
        driver_class("usb")
