"""The control loop in a thread of its own, with its own asyncio event loop.

Why a thread: the web side encodes and sends thousands of telemetry frames a second and parses
REST bodies; on the same event loop each of those would be a slice of time the tick waits for.
In its own thread the tick only competes for the GIL, and the interpreter's switch interval is
lowered so that a busy web thread hands the GIL back within half a millisecond instead of five.
Where the OS permits (root or CAP_SYS_NICE), the thread runs SCHED_FIFO: on a shared 2-core
machine, telemetry clients and other processes would otherwise delay its wake-ups by
milliseconds (the bench measures both). The tick itself stays asyncio-driven (drivers are
async; a serial driver awaits its replies).
"""

from __future__ import annotations

import asyncio
import sys
import threading

from antiswing.daemon.service import CraneService
from antiswing.errors import DriverError
from antiswing.realtime import request_fifo

SWITCH_INTERVAL_S = 0.0005


REALTIME_PRIORITY = 10   # SCHED_FIFO level: above every ordinary process, below kernel threads


class ControlThread:
    def __init__(self, service: CraneService, switch_interval_s: float = SWITCH_INTERVAL_S,
                 realtime: bool = True):
        self.service, self.want_realtime = service, realtime
        self.switch_interval_s = switch_interval_s
        self.error: BaseException | None = None
        self._thread: threading.Thread | None = None

    def start(self, timeout: float = 30.0) -> None:
        """Start ticking; returns once the first tick ran (or raises why it could not)."""
        self._previous_interval = sys.getswitchinterval()
        sys.setswitchinterval(self.switch_interval_s)
        self._thread = threading.Thread(target=self._main, name="antiswing-control",
                                        daemon=True)
        self._thread.start()
        while self.service.loop.tick == 0 and self._thread.is_alive():
            self._thread.join(0.01)
            timeout -= 0.01
            if timeout <= 0:
                raise DriverError("the control loop did not start within its time-out")
        if self.error is not None:
            raise self.error

    def _main(self) -> None:
        self.service.realtime = self.want_realtime and request_fifo(REALTIME_PRIORITY)
        try:
            asyncio.run(self.service.run())
        except BaseException as exc:   # reported to start() / stop(); the driver is safe already
            self.error = exc

    def stop(self, timeout: float = 10.0) -> None:
        """Stop ticking: the driver is put in safe state and closed, the recording finished."""
        self.service.stop()
        if self._thread is not None:
            self._thread.join(timeout)
            sys.setswitchinterval(self._previous_interval)
        self.service.recorder.wait(timeout)

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()
