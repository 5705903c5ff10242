"""`antiswing model compare|diagnose|fit|effects`: the model workbench on a recording."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from antiswing.cli import (UsageError, add_effects_dir_option, check_seed, load_effects_dirs,
                           print_json)

ACTIONS = ("compare", "diagnose", "fit", "effects", "excite", "calibrate")
# An identification run needs about a minute; ten minutes (60 000 rows, a 10 MB file, half a
# minute to simulate) is far more than any fit uses. Unbounded, 1e9 s asked for 745 GiB.
EXCITE_SECONDS = (5.0, 600.0)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "model", help="compare the model with a recording, find what is missing, fit it",
        description="The model workbench: `compare` predicts each channel from the measured "
                    "inputs over a horizon; `diagnose` adds residual analysis and ranks the "
                    "effects of the vocabulary by how much error they remove on held-out "
                    "data; `fit` fits the listed effects and shows the error ladder; "
                    "`effects` lists the vocabulary; `excite` makes a lab-like identification "
                    "run (PD tracking of the references (39), (41)) on the simulated crane, "
                    "optionally with hidden effects the sidecar does not mention; "
                    "`calibrate` fits the parameter file's motor gains, friction and cable "
                    "length to one or more recordings and writes the result to --out.")
    parser.add_argument("action", choices=ACTIONS)
    parser.add_argument("recording", nargs="?", type=Path, metavar="REC.csv",
                        help="recording (docs/formats.md §2); its sidecar gives the crane parameters")
    # several recordings of one crane: calibrate fits them jointly; compare, diagnose and fit
    # cross-validate across them (fitted on some, scored on the others)
    parser.add_argument("more", nargs="*", type=Path, metavar="REC2.csv",
                        help="further recordings of the same crane: calibrate fits them "
                             "jointly; compare, diagnose and fit cross-validate across them")
    parser.add_argument("--model", action="append", default=[], metavar="LIST",
                        help="effects to add to the base model, NAME[:AXIS],... (fitted); "
                             "may repeat; a value term:CHANNEL:EXPRESSION[; NAME=START"
                             "[LOW,HIGH]; ...] is a user term (a force on that equation), "
                             "sensor:CHANNEL:EXPRESSION[; ...] a sensor term (the CHANNEL "
                             "reading as a formula of the true positions, e.g. "
                             "'sensor:phi:(1 + k)*phi') (docs/formats.md)")
    parser.add_argument("--config", type=Path, default=None, metavar="P.json",
                        help="crane parameter file; defaults to the recording's sidecar")
    parser.add_argument("--horizon", type=float, default=None, metavar="S",
                        help="prediction horizon in seconds (default 1.0: half a swing period)")
    parser.add_argument("--plots", type=Path, default=None, metavar="DIR",
                        help="also write pictures (PNG) into DIR")
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    parser.add_argument("--auto", action="store_true",
                        help="diagnose: follow the advice by itself (add the top significant "
                             "effect, diagnose again, until none is left) and print the ladder")
    add_effects_dir_option(parser)
    excite = parser.add_argument_group("excite")
    excite.add_argument("--out", type=Path, metavar="PATH",
                        help="excite: recording to write; calibrate: parameter file to write")
    excite.add_argument("--hidden", default="", metavar="LIST",
                        help="effects the simulated crane has, at their typical values; "
                             "written nowhere in the recording (a blind test)")
    excite.add_argument("--seconds", type=float, default=60.0,
                        help=f"length of the run, {EXCITE_SECONDS[0]:g}-{EXCITE_SECONDS[1]:g} s "
                             "(default 60: an identification run needs about a minute)")
    excite.add_argument("--seed", type=int, default=0, metavar="N",
                        help="seed of the encoder noise, a non-negative integer")
    parser.set_defaults(func=run, late_positionals=_late_recordings)


def _late_recordings(args: argparse.Namespace, words: list[str]) -> None:
    """Recordings named after an option (`model diagnose --auto REC.csv`): argparse gives
    the optional positionals nothing when an option comes between them and the action, and
    leaves the recordings over as unrecognised."""
    paths = [Path(word) for word in words]
    if args.recording is None:
        args.recording = paths.pop(0)
    args.more.extend(paths)


def _progress(message: str) -> None:
    print(f"antiswing model: {message}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    from antiswing.config import load_config
    from antiswing.errors import InputError
    from antiswing.ident import workbench
    from antiswing.ident.predict import DEFAULT_HORIZON_S

    load_effects_dirs(args.effects_dir)
    if args.action == "effects":
        return _effects(args)
    if args.action == "excite":
        return _excite(args)
    if args.action == "calibrate":
        from antiswing.commands import model_calibrate
        return model_calibrate.run(args, _progress)
    if args.recording is None:
        raise UsageError(f"model {args.action} needs a recording REC.csv")
    paths = [args.recording, *args.more]
    if args.auto and args.action != "diagnose":
        raise UsageError(f"--auto goes with model diagnose, not model {args.action}")
    horizon = DEFAULT_HORIZON_S if args.horizon is None else args.horizon
    config = load_config(args.config) if args.config else None
    action = "auto" if args.auto else args.action
    try:
        outcome = workbench.run_on_recordings(action, paths, args.model, horizon, config,
                                              _progress)
    except InputError as exc:  # an argument, not the data: a usage error (exit 2)
        raise UsageError(str(exc).replace("horizon_s", "--horizon")
                         .replace("fit needs a model", "model fit needs --model LIST")) from exc
    document = outcome.document
    if args.plots:
        specs, final = list(outcome.specs), document
        if args.auto:  # the pictures of the final diagnose, with the effects it added
            final = document["diagnose"]
            specs += workbench.model_specs(",".join(s["added"] for s in document["steps"][1:]))
        document["plots"] = [str(p) for p in _plots(args, outcome.recordings, specs, final)]
    if args.json:
        print_json(document)
    else:
        print(_auto_summary(document) if args.auto else _summary(args.action, document))
    return 0


def _auto_summary(doc: dict) -> str:
    lines = ["followed the advice (diagnose, add the top significant effect, diagnose again):"]
    for step in doc["steps"]:
        name = "+".join(step["model"]) or "base"
        times = f"{step['times_floor']:5.1f}× floor" if step["times_floor"] else ""
        gain = (f"  (−{100 * step['held_out_reduction']:.0f} % held-out)"
                if step["added"] else "")
        lines.append(f"  {name:48s} error {step['normalised_error']:.4f}  {times}{gain}")
        lines.append(f"  {'':48s} {_fits(step['fit_percent'])}")
    lines.append(doc["stopped"])
    lines.append(doc["diagnose"]["verdict"])
    return "\n".join(lines)


def _plots(args, series: list, specs, document) -> list[Path]:
    """The pictures of `document`; the prediction one per recording (NAME_2.png … for the
    further ones)."""
    from antiswing.ident import plots
    from antiswing.ident.workbench import base_model

    model = base_model(series[0], specs)
    if "params" in document and specs:
        values = {name: entry["value"] for name, entry in document["params"].items()}
        model = model.with_effects([_with_fitted(spec, values) for spec in specs])
    out = [plots.compare_figure(part, model, document["horizon_s"], args.plots /
                                f"{args.action}_prediction{f'_{k + 1}' if k else ''}.png")
           for k, part in enumerate(series)]
    if args.action == "diagnose":
        out.append(plots.residual_figure(document, args.plots / "diagnose_residuals.png"))
        out.append(plots.candidates_figure(document, args.plots / "diagnose_candidates.png"))
    if args.action == "fit":
        out.append(plots.ladder_figure(document["ladder"], args.plots / "fit_ladder.png"))
    return out


def _with_fitted(spec, values: dict):
    prefix = spec.label + "."
    return spec.with_values({k[len(prefix):]: v for k, v in values.items()
                             if k.startswith(prefix)})


def _fits(fit_percent: dict) -> str:
    """Fit percent of the channels that have one (an unmeasured channel has none)."""
    return "  ".join(f"{c} {v:6.2f} %" for c, v in fit_percent.items() if v is not None)


def _summary(action: str, doc: dict) -> str:
    lines = [f"model: base{''.join('+' + m for m in doc['model'])}   horizon {doc['horizon_s']:g} s"]
    lines.append(f"fit percent   {_fits(doc['fit_percent'])}")
    if doc.get("free_run", {}).get("fit_percent"):
        lines.append(f"free run      {_fits(doc['free_run']['fit_percent'])}")
    for entry in doc.get("recordings", []):
        lines.append(f"  {entry['path']}: {_fits(entry['fit_percent'])}")
        if "fit_percent_held_out" in entry:
            lines.append(f"    held out (effects fitted on the other recordings): "
                         f"{_fits(entry['fit_percent_held_out'])}")
    for name, entry in doc.get("params", {}).items():
        stderr = entry["stderr"]
        lines.append(f"  {name} = {entry['value']:.5g}" + (f" ± {stderr:.2g}" if stderr else ""))
    if action == "diagnose":
        lines.append("candidates (held-out error reduction; * significant, ! helps only with "
                     "an implausible value):")
        for c in doc["candidates"][:8]:
            label = c["effect"] + (f":{c['axis']}" if c["axis"] else "")
            mark = "*" if c["significant"] else "!" if not c["plausible"] else " "
            lines.append(f" {mark} {label:34s} {100 * c['error_reduction']:7.1f} %")
        lines.append(doc["verdict"])
        proposal = (doc.get("unexplained") or {}).get("proposal")
        if proposal:
            lines.append(f"proposed term (removes {100 * proposal['error_reduction']:.0f} % "
                         f"held out; add it with --model as it is):\n  '{proposal['term']}'")
    if action == "fit":
        lines.append("error ladder (held-out):")
        for step in doc["ladder"]:
            name = "+".join(step["model"]) or "base"
            lines.append(f"  {name:40s} {_fits(step['fit_percent'])}")
    return "\n".join(lines)


def _effects(args) -> int:
    from antiswing.ident.workbench import effects_document

    document = effects_document()
    if args.json:
        print_json(document)
        return 0
    for entry in document["effects"]:
        axes = ",".join(entry["axes"]) or "-"
        params = ", ".join(f"{p['name']} [{p['unit']}]" for p in entry["params"])
        print(f"{entry['effect']:28s} {axes:18s} {params}\n    {entry['physics']}")
    return 0


def _excite(args) -> int:
    from antiswing.config import default_config, load_config
    from antiswing.ident import synth
    from antiswing.recording import write_recording
    from antiswing.sim.effects import parse_effects

    if args.out is None:
        raise UsageError("model excite needs --out REC.csv")
    low, high = EXCITE_SECONDS
    if not low <= args.seconds <= high:
        raise UsageError(f"--seconds must be within {low:g}-{high:g} s, got {args.seconds:g}")
    check_seed(args.seed)
    config = load_config(args.config) if args.config else default_config()
    hidden = parse_effects(args.hidden)
    columns = synth.generate(config, hidden, seconds=args.seconds, seed=args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_recording(args.out, columns, config, {
        "controller": "PD tracking of eqs. (39), (41) with light anti-swing feedback",
        "notes": "synthetic identification run"})
    print(args.out)
    return 0
