"""Asking the OS for real-time (SCHED_FIFO) scheduling of the calling thread.

The daemon's control thread, the board emulator and the fault-injecting proxy each ask for it
at their own level, so that on a shared machine the one that must keep a beat wins the CPU.
"""

from __future__ import annotations

import os


def request_fifo(priority: int) -> bool:
    """SCHED_FIFO at `priority` for the calling thread; False where it is not permitted (not
    root, no CAP_SYS_NICE) or not available on this OS."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, PermissionError, OSError):
        return False
    return True
