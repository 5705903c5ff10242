"""`antiswing board-emulator`: a simulated interface board behind a pseudo-terminal."""

from __future__ import annotations

import json
import signal
import sys
import threading
import time

from antiswing.cli import UsageError, check_seed
from antiswing.config import default_config, load_config
from antiswing.sim.effects import parse_effects


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "board-emulator", help="a simulated interface board on a pseudo-terminal",
        description="Run the interface board's firmware (docs/wire_protocol.md) on the "
                    "simulated crane behind a pseudo-terminal. Prints the device path on "
                    "stdout (use it as `antiswing daemon --driver serial --device PATH`), then "
                    "runs until SIGINT or SIGTERM.")
    parser.add_argument("--config", metavar="P.json", help="crane parameter file (docs/formats.md §1; "
                        "default: the example crane of docs/formats.md)")
    parser.add_argument("--effects", default="", metavar="LIST",
                        help="plant effects NAME[:AXIS],… (docs/formats.md §4)")
    parser.add_argument("--sensors", choices=("ideal", "realistic"), default="realistic",
                        help="encoder model (default realistic: whole quadrature counts)")
    parser.add_argument("--noise-counts", type=float, default=0.0,
                        help="Gaussian encoder noise in counts (realistic sensors)")
    parser.add_argument("--seed", type=int, default=None, help="noise seed")
    parser.add_argument("--watchdog-ms", type=int, default=50,
                        help="default watchdog time the board reports (1..1000; the host's "
                             "Enable sets the one in force)")
    parser.add_argument("--step", action="store_true",
                        help="no clock of its own: each Poll advances the board one period")
    parser.add_argument("--audit", metavar="FILE.json",
                        help="on exit, write what the board received and applied: every "
                             "Command applied as [seq, dac_x, dac_gamma], refused frames")
    parser.set_defaults(func=run)


def run(args) -> int:
    from antiswing.drivers.emulator import open_emulator

    check_seed(args.seed)
    if not 1 <= args.watchdog_ms <= 1000:
        raise UsageError(f"--watchdog-ms must be in 1..1000, got {args.watchdog_ms}")
    if args.noise_counts and args.sensors == "ideal":
        raise UsageError("--noise-counts needs --sensors realistic")
    config = load_config(args.config) if args.config else default_config()
    emulator = open_emulator(config, parse_effects(args.effects), paced=not args.step,
                             watchdog_ms=args.watchdog_ms, sensors=args.sensors,
                             noise_counts=args.noise_counts, seed=args.seed, realtime=True)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.set())
    try:
        print(emulator.device, flush=True)
        mode = "stepping on each poll" if args.step else "paced at 100 Hz"
        time.sleep(0.05)   # let the board's thread ask for its priority before saying
        priority = "real-time priority" if emulator.realtime else "normal priority"
        print(f"board emulator {mode} ({priority}) on {emulator.device}; SIGINT or SIGTERM "
              "stops it", file=sys.stderr, flush=True)
        while not stop.wait(0.5):
            pass
    finally:
        emulator.stop()
        if args.audit:
            write_audit(args.audit, emulator.firmware)
    return 0


def write_audit(path: str, firmware) -> None:
    """What the board did, for a host to compare with what it sent."""
    snapshot = firmware.snapshot()
    document = {"commands_applied": snapshot.commands_applied,
                "applied": [list(entry) for entry in firmware.applied],
                "rx_errors": snapshot.rx_errors, "rx_stale": snapshot.rx_stale,
                "last_rx_error": snapshot.last_rx_error,
                "watchdog_tripped": snapshot.watchdog_tripped}
    with open(path, "w", encoding="utf-8") as out:
        json.dump(document, out)
