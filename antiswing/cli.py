"""The `antiswing` command line: one module per subcommand under antiswing/commands/.

Exit status 0 on success, 2 on a usage error, 1 on a runtime error with one clear line on
stderr (a traceback only with --debug), as docs/formats.md §3 fixes.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path

from antiswing import __version__
from antiswing.errors import AntiswingError, InputError
from antiswing.jsonready import json_ready

# Subcommand modules, each with `register(subparsers)`; the parser it adds sets `func`.
COMMANDS = (
    "antiswing.commands.simulate",
    "antiswing.commands.daemon",
    "antiswing.commands.console",
    "antiswing.commands.up",
    "antiswing.commands.paper",
    "antiswing.commands.model",
    "antiswing.commands.identify",
    "antiswing.commands.board_emulator",
)


class UsageError(AntiswingError):
    """Raised by a command for a usage problem argparse could not see (exit status 2)."""


def check_seed(seed: int | None, option: str = "--seed") -> int | None:
    """A noise seed as numpy takes one: a non-negative integer (UsageError otherwise)."""
    if seed is not None and seed < 0:
        raise UsageError(f"{option} must be a non-negative integer, got {seed}")
    return seed


def add_effects_dir_option(parser: argparse.ArgumentParser) -> None:
    """`--effects-dir DIR` (may repeat): users' own effect modules join the vocabulary."""
    parser.add_argument("--effects-dir", action="append", default=[], type=Path, metavar="DIR",
                        help="also load your own effect modules from DIR (the shape of "
                             "sim/effects/*.py: an EFFECT object); they join the vocabulary; "
                             "may repeat")


def load_effects_dirs(folders) -> None:
    """Load the `--effects-dir` folders: a missing folder is a bad argument (exit 2), a broken
    module in one an error naming the file (ConfigError from the loader, exit 1)."""
    from antiswing.sim.effects import load_folder

    for folder in folders:
        if not Path(folder).is_dir():
            raise UsageError(f"--effects-dir {folder}: no such folder")
        load_folder(folder)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="antiswing",
        description="Anti-swing control of laboratory tower cranes (after Omar & Nayfeh 2005): "
                    "the simulated crane, the control daemon and console, the paper's results "
                    "and the model workbench.")
    parser.add_argument("--version", action="version", version=f"antiswing {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(name).register(subparsers)
    return parser


def print_json(document) -> None:
    """Print exactly one JSON document on stdout (the --json contract)."""
    sys.stdout.write(json.dumps(json_ready(document), indent=2, allow_nan=False) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, left_over = parser.parse_known_args(argv)
    late_positionals = getattr(args, "late_positionals", None)
    if left_over and late_positionals and not any(w.startswith("-") for w in left_over):
        late_positionals(args, left_over)
    elif left_over:
        parser.error(f"unrecognized arguments: {' '.join(left_over)}")
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except (UsageError, InputError) as exc:  # a bad argument, as docs/formats.md §3 counts it
        if args.debug:
            raise
        print(f"antiswing {args.command}: {exc}", file=sys.stderr)
        return 2
    except (AntiswingError, OSError) as exc:
        if args.debug:
            raise
        print(f"antiswing {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except MemoryError:
        if args.debug:
            raise
        print(f"antiswing {args.command}: error: out of memory (a recording or an argument "
              "too large for this machine)", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    # `python -m antiswing.cli` runs this file as __main__: the commands raise the UsageError of
    # antiswing.cli, which __main__'s own class would not catch (a usage error exited 1, not 2)
    from antiswing.cli import main as package_main

    sys.exit(package_main())
