"""Controller design in a worker process, so that designing a law never stalls the 100 Hz tick.

Designing a delay, delay2, swing-PD or fuzzy law is a search over the closed loop's roots (a
quarter of a second to several seconds of numpy and scipy calls). In a thread of the daemon it
holds the GIL in thousands of short stretches, each one a delay for the control thread: a grid
of 125 `PUT /api/controller` cost 114 missed ticks that way (bench/bench_design.py measures it).
One spawned worker process designs instead (started on first use and kept: its design caches
stay warm) and sends back the finished controller, which pickles in about a kilobyte and
unpickles in a tenth of a millisecond. A refusal raised in the worker (InputError, ConfigError,
which pickle with their message) comes back to the caller as the same exception, so the REST
handler answers 422 exactly as if the design had run in the daemon.

A separate pool from the workbench's (daemon/analysis.py): a diagnose takes many seconds, and
a controller change must not queue behind one.
"""

from __future__ import annotations

import atexit
import concurrent.futures
from typing import Any

from antiswing.config import CraneConfig
from antiswing.control.laws import CONTROLLER_NAMES, make_controller
from antiswing.daemon.workers import Worker
from antiswing.errors import DriverError, InputError

# The daemon holds, decelerates and jogs through the controller's position feedback: the
# feed-forward law `none` has none (under friction compensation a "held" jib kept slewing), so
# it exists for offline simulation only.
DAEMON_CONTROLLERS = tuple(name for name in CONTROLLER_NAMES if name != "none")

WORKER = Worker()


def design(name: str, params: dict[str, Any], config: CraneConfig):
    """A new controller object for the daemon (runs in the worker, or inline where cheap)."""
    if name == "none":
        raise InputError("name: controller 'none' is feed-forward only: the daemon needs "
                         "position feedback to hold and stop the crane (choose one of "
                         f"{', '.join(DAEMON_CONTROLLERS)})")
    if name not in DAEMON_CONTROLLERS:
        raise InputError(f"name: unknown controller {name!r} (available: "
                         f"{', '.join(DAEMON_CONTROLLERS)})")
    return make_controller(name, config, **params)


def shutdown() -> None:
    WORKER.shutdown()


# at exit, while the interpreter can still run the pool's own clean-up (left to the garbage
# collector, it fails noisily once the modules are torn down); queued designs are cancelled
atexit.register(shutdown)


async def build(name: str, params: dict[str, Any], config: CraneConfig):
    """design() in the worker process, awaited; a worker that died is replaced next time."""
    try:
        return await WORKER.run(design, name, dict(params), config)
    except concurrent.futures.BrokenExecutor as exc:
        raise DriverError(f"the controller design worker died ({exc}); try again") from exc
