"""Rate-limited logging: a failure that repeats every tick must not write 100 lines a second.

A log line per event is right for events that are rare; a loop that meets the same failure at
every tick (a board that stopped answering, a tick that keeps overrunning on a loaded machine)
would bury everything else in the log and fill the disk. LogThrottle lets the first `burst`
lines of each kind through in every `window_s`, counts the rest, and says how many it held
back when the kind next gets through.
"""

from __future__ import annotations

import logging
import time
from typing import Callable, Hashable

MAX_KINDS = 256


class LogThrottle:
    def __init__(self, logger: logging.Logger, burst: int = 3, window_s: float = 10.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.logger, self.burst, self.window_s, self.clock = logger, burst, window_s, clock
        self._windows: dict[Hashable, list] = {}   # kind -> [window start, lines, suppressed]

    def log(self, level: int, kind: Hashable, message: str, *args, **kwargs) -> bool:
        """Log `message % args` unless `kind` used up its lines in this window; True if logged.
        `kwargs` go to Logger.log (exc_info, …)."""
        now = self.clock()
        if len(self._windows) > MAX_KINDS:   # kinds are few; a flood of distinct ones is reset
            self._windows.clear()
        window = self._windows.get(kind)
        if window is None or now - window[0] >= self.window_s:
            held_back = window[2] if window else 0
            window = self._windows[kind] = [now, 0, 0]
            if held_back:
                message += f" ({held_back} more like it were not logged in the last " \
                           f"{self.window_s:g} s)"
        if window[1] >= self.burst:
            window[2] += 1
            return False
        window[1] += 1
        self.logger.log(level, message, *args, **kwargs)
        return True

    def suppressed(self, kind: Hashable) -> int:
        window = self._windows.get(kind)
        return window[2] if window else 0
