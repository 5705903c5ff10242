"""`antiswing identify friction`: the paper's least-squares friction estimate, eqs. (23)-(25)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from antiswing.cli import UsageError, print_json


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "identify", help="the paper's least-squares friction identification",
        description="Estimate direction-dependent Coulomb and viscous friction of one drive "
                    "[V, V s/m or V s/rad] from a PD-stabilised run on a persistently exciting "
                    "reference, by the regression of eqs. (23)-(25).")
    parser.add_argument("what", choices=("friction",))
    parser.add_argument("recording", type=Path, metavar="REC.csv")
    parser.add_argument("--axis", choices=("x", "gamma"), default="x")
    parser.add_argument("--config", type=Path, default=None, metavar="P.json",
                        help="crane parameter file; defaults to the recording's sidecar")
    parser.add_argument("--zero-band", type=float, default=None, metavar="V",
                        help="speed below which the drive counts as at rest (eq. 20; default "
                             "0.01 m/s for x, 0.02 rad/s for gamma)")
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from antiswing.config import load_config
    from antiswing.ident import friction_ls
    from antiswing.ident.series import load

    if args.zero_band is not None and not (math.isfinite(args.zero_band) and args.zero_band > 0):
        raise UsageError(f"--zero-band must be a positive speed, got {args.zero_band}")
    config = load_config(args.config) if args.config else None
    document = friction_ls.identify(load(args.recording, config), args.axis, args.zero_band)
    if args.json:
        print_json(document)
        return 0
    unit = "m/s" if args.axis == "x" else "rad/s"
    print(f"friction of the {args.axis} drive ({document['samples']} samples, fit "
          f"{document['fit_percent']:.1f} %):")
    for name, value in document["params"].items():
        per = f" per {unit}" if name.startswith("viscous") else ""
        print(f"  {name:16s} {value:8.4f} ± {document['stderr'][name]:.4f} V{per}")
    return 0
