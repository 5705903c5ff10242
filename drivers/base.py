"""The driver interface: an async crane link with a closed → open → enabled (→ fault) lifecycle.

A driver is what the daemon's control loop talks to: the simulated crane, or an interface
board on a serial line. The base class enforces the lifecycle once, so that no driver can
drive a motor while disabled, and maps any low-level failure to DriverError while latching
the FAULT state (a lost link is never silently retried on the next tick).
"""

from __future__ import annotations

import abc
import dataclasses
import enum
import importlib
import math

from antiswing.errors import DriverError


class DriverState(str, enum.Enum):
    CLOSED = "closed"
    OPEN = "open"          # link up, amplifiers disabled: reads work, writes are refused
    ENABLED = "enabled"    # amplifiers on: writes drive the motors
    FAULT = "fault"        # link lost or hardware error; only safe_stop() and close() work


class Status(enum.IntFlag):
    """Status bits carried by every sample (and by telemetry)."""

    LINK_OK = 1
    ENABLED = 2
    FAULT = 4
    WATCHDOG = 8       # the driver zeroed a command that was not renewed in time
    ESTIMATED = 16     # no new measurement for this tick: extrapolated from the last ones


@dataclasses.dataclass(frozen=True, slots=True)
class Sample:
    """One measurement: driver time [s], positions [m, rad], swing [rad], cable length [m]."""

    t: float
    x: float
    gamma: float
    phi: float
    theta: float
    L: float
    flags: Status

    def is_finite(self) -> bool:
        return all(math.isfinite(v) for v in (self.t, self.x, self.gamma, self.phi, self.theta))


class Driver(abc.ABC):
    """Base of every driver; subclasses implement the underscore hooks."""

    name = "abstract"

    def __init__(self) -> None:
        self._state = DriverState.CLOSED
        self.fault_reason = ""

    @property
    def state(self) -> DriverState:
        return self._state

    # --- lifecycle ------------------------------------------------------------------------
    async def open(self) -> None:
        self._require(DriverState.CLOSED, "open")
        await self._guard(self._open())
        self._state = DriverState.OPEN

    async def close(self) -> None:
        if self._state is DriverState.CLOSED:
            return
        try:
            await self.safe_stop()
        finally:
            await self._close()
            self._state = DriverState.CLOSED

    async def enable(self) -> None:
        if self._state is DriverState.ENABLED:
            return
        self._require(DriverState.OPEN, "enable")
        await self._guard(self._enable())
        self._state = DriverState.ENABLED

    async def disable(self) -> None:
        if self._state is DriverState.ENABLED:
            await self.safe_stop()

    async def safe_stop(self) -> None:
        """Zero the outputs and disable the amplifiers; works in every state, never raises for
        a link that is already gone (there is nothing more a caller could do)."""
        if self._state is DriverState.CLOSED:
            return
        try:
            await self._safe_stop()
        except (DriverError, OSError) as exc:
            self._fault(f"safe stop failed: {exc}")
        if self._state is DriverState.ENABLED:
            self._state = DriverState.OPEN

    async def reset_fault(self) -> None:
        """Leave FAULT by reopening the link (the caller re-enables explicitly)."""
        if self._state is not DriverState.FAULT:
            return
        await self._close()
        self._state = DriverState.CLOSED
        self.fault_reason = ""
        await self.open()

    def reconfigure(self, config) -> None:
        """The crane parameters changed (cable length, load): most hardware needs nothing."""

    # --- I/O ------------------------------------------------------------------------------
    async def read(self) -> Sample:
        if self._state not in (DriverState.OPEN, DriverState.ENABLED):
            raise DriverError(f"driver {self.name}: cannot read while {self._state.value}")
        return await self._guard(self._read())

    async def write(self, u_x: float, u_gamma: float) -> None:
        if self._state is not DriverState.ENABLED:
            raise DriverError(f"driver {self.name}: cannot write while {self._state.value}")
        if not (math.isfinite(u_x) and math.isfinite(u_gamma)):
            raise DriverError(f"driver {self.name}: refusing non-finite command "
                              f"u_x={u_x}, u_gamma={u_gamma}")
        await self._guard(self._write(u_x, u_gamma))

    # --- helpers --------------------------------------------------------------------------
    def _require(self, state: DriverState, action: str) -> None:
        if self._state is not state:
            raise DriverError(f"driver {self.name}: cannot {action} while {self._state.value}")

    def _fault(self, reason: str) -> None:
        # the first reason is the one that explains; what failed after it is a consequence
        if self._state is not DriverState.FAULT or not self.fault_reason:
            self.fault_reason = reason
        self._state = DriverState.FAULT

    async def _guard(self, awaitable):
        try:
            return await awaitable
        except (DriverError, OSError) as exc:
            self._fault(str(exc))
            if isinstance(exc, DriverError):
                raise
            raise DriverError(f"driver {self.name}: {exc}") from exc

    def status(self) -> Status:
        flags = Status(0)
        if self._state in (DriverState.OPEN, DriverState.ENABLED):
            flags |= Status.LINK_OK
        if self._state is DriverState.ENABLED:
            flags |= Status.ENABLED
        if self._state is DriverState.FAULT:
            flags |= Status.FAULT
        return flags

    # --- hooks for subclasses --------------------------------------------------------------
    @abc.abstractmethod
    async def _open(self) -> None: ...

    @abc.abstractmethod
    async def _close(self) -> None: ...

    async def _enable(self) -> None:
        """Switch the amplifiers on (nothing to do for drivers without them)."""

    @abc.abstractmethod
    async def _safe_stop(self) -> None: ...

    @abc.abstractmethod
    async def _read(self) -> Sample: ...

    @abc.abstractmethod
    async def _write(self, u_x: float, u_gamma: float) -> None: ...


# Driver name -> "module:Class", imported on first use so that a driver whose dependencies are
# missing only fails when someone asks for it.
_REGISTRY: dict[str, str] = {
    "sim": "antiswing.drivers.sim:SimDriver",
    "serial": "antiswing.drivers.serial:SerialDriver",
}


def register(name: str, target: str) -> None:
    """Make a driver class (given as "module:Class") available under `name`."""
    _REGISTRY[name] = target


def names() -> list[str]:
    return sorted(_REGISTRY)


def driver_class(name: str) -> type[Driver]:
    """The driver class registered under `name`; DriverError names the choices otherwise."""
    target = _REGISTRY.get(name)
    if target is None:
        raise DriverError(f"unknown driver {name!r} (choose from {', '.join(names())})")
    module_name, _, class_name = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise DriverError(f"driver {name!r} is not available: {exc}") from exc
    return getattr(module, class_name)
