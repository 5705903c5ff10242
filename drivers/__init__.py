"""Crane drivers: the async interface of base.py and its implementations, chosen by name."""

from antiswing.drivers.base import Driver, DriverState, Sample, Status, driver_class, names

__all__ = ["Driver", "DriverState", "Sample", "Status", "driver_class", "names"]
