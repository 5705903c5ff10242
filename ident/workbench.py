"""The workbench's operations as plain-dict documents (docs/formats.md §3), for the CLI and the daemon."""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Callable, Sequence

import numpy as np

from antiswing.errors import IdentificationError, InputError
from antiswing.ident import calibrate
from antiswing.ident import diagnose as dg
from antiswing.ident import evidence, residuals, sensor_terms, terms
from antiswing.ident import series as sr
from antiswing.ident import unexplained as ux
from antiswing.ident.objective import Free, channel_spread, normalised_error
from antiswing.ident.predict import (DEFAULT_HORIZON_S, channel_dict, fit_percent, free_run,
                                     windows)
from antiswing.ident.series import CHANNELS, SMOOTH_WINDOW, Series, load
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.effects import EffectSpec, parse_effects, registry
from antiswing.sim.sensors import encoder_resolutions

Progress = Callable[[str], None] | None
_USER_TERM = re.compile(r",\s*(term|sensor):")


def model_specs(model: str | Sequence[str] | None) -> list[EffectSpec]:
    """The effects and user terms of `--model` values (one string or several, the lists add
    up), at their fit starting values (they are fitted). In a value, an item starting with
    `term:` (a force) or `sensor:` (a reading) is a user term running to the value's end: its
    commas are the formula's."""
    values = [model] if isinstance(model, str) else list(model or ())
    specs: list[EffectSpec] = []
    for value in values:
        text = "," + value
        found = _USER_TERM.search(text)
        cut = found.start() if found else len(text)
        specs.extend(parse_effects(text[1:cut], use="start"))
        if found:
            tail = text[cut + 1:]
            specs.append(sensor_terms.parse_sensor(tail) if found.group(1) == "sensor"
                         else terms.parse_term(tail))
    labels = [spec.label for spec in specs]
    repeated = sorted({label for label in labels if labels.count(label) > 1})
    if repeated:
        raise InputError(f"listed twice in --model: {', '.join(repeated)}")
    return specs


def base_model(series: Series, specs: Sequence[EffectSpec] = ()) -> CraneModel:
    """The parameter file's model (its effects included) less any effect `specs` will fit."""
    model = CraneModel.from_config(series.config)
    listed = {spec.label for spec in specs}
    return CraneModel(model.config, tuple(e for e in model.effects if e.label not in listed))


def fitted_model(series: Series, specs: Sequence[EffectSpec], horizon_s: float,
                 progress: Progress = None, start: np.ndarray | None = None
                 ) -> tuple[CraneModel, dict]:
    """The config's model plus `specs` fitted on the whole recording; and their params. An
    effect the parameter file already has and `specs` lists again is refitted, not doubled.
    Several effects are fitted in their order (diagnose.fit_in_order), or from `start`."""
    base = base_model(series, specs)
    if not specs:
        return base, {}
    if progress:
        progress(f"fitting {', '.join(s.label for s in specs)}")
    wins = windows(series, horizon_s)
    result = dg.fit_in_order(series, base, tuple(specs), wins, channel_spread(series, wins),
                             start)
    return base.with_effects(result.specs), result.params(Free(tuple(specs)))


def _free_run_summary(series: Series, model: CraneModel) -> dict:
    """Fit and RMS of the free run; null where it diverged (a drifting double integrator can
    leave any range a model was made for)."""
    try:
        free = free_run(series, model)
    except IdentificationError:
        return {"fit_percent": None, "rms": None, "diverged": True}
    with np.errstate(over="ignore", invalid="ignore"):
        rms = np.sqrt(((free - series.y) ** 2).mean(axis=0))
        fit = fit_percent(series.y, free)
    if not np.isfinite(rms).all():
        return {"fit_percent": None, "rms": None, "diverged": True}
    return {"fit_percent": _measured(series, fit), "rms": _measured(series, rms)}


def _measured(series: Series, values: np.ndarray) -> dict:
    """channel_dict with null for the channels no sensor measured (series.py)."""
    return channel_dict(np.where(series.measured, values, np.nan))


def _fit(series: Series, measured: np.ndarray, predicted: np.ndarray) -> dict:
    """Fit percent per channel of (…, 4) predictions of (…, 4) measurements."""
    return _measured(series, fit_percent(measured.reshape(-1, 4), predicted.reshape(-1, 4)))


def _prediction_summary(series: Series, model: CraneModel, horizon_s: float
                        ) -> tuple[dict, tuple]:
    """compare's document, and (windows, spread, per-window SSE, predictions) for more."""
    wins = windows(series, horizon_s)
    spread = channel_spread(series, wins)
    sse, pred = dg.base_scores(series, model, wins, spread)
    measured = series.y[wins.samples()]
    err = pred - measured
    flat_y, flat_err = measured.reshape(-1, 4), err.reshape(-1, 4)
    return {
        "fit_percent": _fit(series, flat_y, pred),
        "rms": _measured(series, np.sqrt((flat_err ** 2).mean(axis=0))),
        "normalised_error": normalised_error(sse.sum()),
        "windows": int(len(wins.starts)),
        "error_over_time": {"t_start": series.t[wins.starts].round(4).tolist(),
                            "normalised_error": np.sqrt(sse / 4.0 * len(sse)).round(6).tolist()},
        "error_vs_horizon": {
            "t_s": (series.dt * np.arange(1, wins.length + 1)).round(4).tolist(),
            "rms": {c: np.sqrt((err[:, :, i] ** 2).mean(axis=0)).round(8).tolist()
                    for i, c in enumerate(CHANNELS) if series.measured[i]}},
        **({"free_run": _free_run_summary(series, model)} if series.part is None else {}),
    }, (wins, spread, sse, pred)


def _recordings(series: Series, model: CraneModel, horizon_s: float,
                held_out: np.ndarray | None = None) -> list[dict]:
    """Per recording of a joined series (series.join): its own fit, error and free run; with
    `held_out` (W, H, 4) the fit of predictions made by effects fitted on the other fold of
    recordings (diagnose.window_folds)."""
    out = []
    wins = windows(series, horizon_s)
    for k, part in enumerate(sr.parts(series)):
        summary, _ = _prediction_summary(part, model, horizon_s)
        entry = {key: summary[key] for key in ("fit_percent", "rms", "normalised_error",
                                                "windows", "free_run")}
        if held_out is not None:
            rows = series.part[wins.starts] == k
            entry["fit_percent_held_out"] = _fit(series, series.y[wins.samples()[rows]],
                                                 held_out[rows])
        out.append(entry)
    return out


def compare(series: Series, specs: Sequence[EffectSpec] = (),
            horizon_s: float = DEFAULT_HORIZON_S, progress: Progress = None) -> dict:
    """`model compare`: prediction over the horizon and free run, per channel.

    Parameters
    ----------
    series : Series
        The recording, validated (`series.load`, `series.from_columns`).
    specs : sequence of EffectSpec
        Effects to add to the parameter file's model, fitted on the whole recording first
        (`model_specs("NAME[:AXIS],...")`); empty: the model as the file has it.
    horizon_s : float
        The prediction horizon [s]: the recording is cut into windows this long, each
        predicted from its measured start.
    progress : callable(str) or None
        Told what is being done (a CLI's progress line); None: nothing is said.

    Returns
    -------
    dict
        The compare document of docs/formats.md §3: `model` (effect labels), `horizon_s`,
        `fit_percent` and `rms` per channel, `normalised_error`, `windows`,
        `error_over_time`, `error_vs_horizon`, `free_run`, and `params` (the fitted values)
        when `specs` is not empty. Numbers may be NaN where a free run diverged (json_ready
        makes them null).
    """
    model, params = fitted_model(series, specs, horizon_s, progress)
    summary, (wins, spread, _, _) = _prediction_summary(series, model, horizon_s)
    doc = {"model": model.labels, "horizon_s": horizon_s, **summary,
           **({"params": params} if params else {})}
    if series.part is not None:
        held_out = None
        if specs:  # the standard test: effects fitted on some recordings, scored on the others
            base = base_model(series, specs)
            base_sse, _ = dg.base_scores(series, base, wins, spread)
            held_out = dg.cross_validate(series, base, tuple(specs), wins, spread,
                                         base_sse).predictions
        doc["recordings"] = _recordings(series, model, horizon_s, held_out)
    return doc


def diagnose(series: Series, specs: Sequence[EffectSpec] = (),
             horizon_s: float = DEFAULT_HORIZON_S, progress: Progress = None,
             start: np.ndarray | None = None) -> dict:
    """`model diagnose`: compare, where it fails, and the candidate effects ranked.

    Parameters
    ----------
    series : Series
        The recording, validated (`series.load`, `series.from_columns`).
    specs : sequence of EffectSpec
        Effects to add to the parameter file's model, fitted on the whole recording first
        (`model_specs("NAME[:AXIS],...")`); empty: the model as the file has it.
    horizon_s : float
        The prediction horizon [s]: the recording is cut into windows this long, each
        predicted from its measured start.
    progress : callable(str) or None
        Told what is being done (a CLI's progress line); None: nothing is said.
    start : ndarray or None
        Where the fit of `specs` starts (θ of all of them, see `fitted_model`); None: the
        effects' own starts, added one after the other.

    Returns
    -------
    dict
        The compare document plus `candidates` (every effect of the vocabulary scored on
        held-out windows, best first), `missing` (the significant ones, NAME[:AXIS]),
        `noise_floor`, `unexplained` (what no effect explains, or None when the model
        predicts to the floor), `verdict` (in words), `residuals` and `criterion`.
    """
    model, params = fitted_model(series, specs, horizon_s, progress, start)
    summary, (wins, spread, sse, pred) = _prediction_summary(series, model, horizon_s)
    weighted = (pred - series.y[wins.samples()]) / spread
    listed = {spec.label for spec in specs}
    ranked, _ = dg.rank(series, model, wins, progress,
                        tuple(e for e in model.effects if e.label in listed))
    regimes = residuals.regimes(series, wins, weighted)
    seen = evidence.Observed(residuals.equation_residuals(series, model), regimes)
    fitted = {item.spec.label: dg.fitted_values(item) for item in ranked}
    docs = [dg.candidate_document(item, series, wins, seen, fitted) for item in ranked]
    error = summary["normalised_error"]
    # The form of a missing term is looked for only when no effect of the vocabulary is
    # significant: the advice is then to add that effect first (a term fitted before it would
    # absorb part of it), and discovery is a third of a diagnose's time.
    significant = any(d["significant"] for d in docs)
    missing, floor, white = unexplained_part(series, model, wins, spread, pred, error,
                                             propose=not significant)
    file_values = (file_values_check(series, model, horizon_s)
                   if missing is not None and not significant else None)
    return {
        "model": model.labels, "horizon_s": horizon_s, **summary,
        **({"params": params} if params else {}),
        "candidates": docs,
        "missing": [d["effect"] if d["axis"] is None else f"{d['effect']}:{d['axis']}"
                    for d in docs if d["significant"]],
        "noise_floor": floor,
        "unexplained": missing,
        "file_values": file_values,
        "verdict": _verdict(docs, error, floor, white, horizon_s, missing, file_values),
        "residuals": {
            "resid": residuals.resid(weighted.reshape(-1, 4),
                                     series.u[wins.samples().ravel()], series.measured_names),
            "horizon_whiteness": white,
            "against_states": residuals.against_states(series, model),
            "regimes": regimes,
            "worst_windows": residuals.worst_windows(series, wins, sse),
        },
        "criterion": (f"significant when the held-out normalised error falls by at least "
                      f"{100 * dg.MIN_REDUCTION:.0f} % and the per-window gain has a paired t "
                      f"of at least {dg.MIN_T:g} (2-fold cross-validation "
                      + ("across recordings: fitted on some, scored on the others, over "
                         if series.part is not None else "over interleaved ")
                      + f"{horizon_s:g} s windows), and its fitted values are physically "
                        f"plausible"),
        **({"recordings": _recordings(series, model, horizon_s)}
           if series.part is not None else {}),
    }


def unexplained_part(series: Series, model: CraneModel, wins, spread: np.ndarray,
                     pred: np.ndarray, error: float,
                     propose: bool = True) -> tuple[dict | None, float, dict]:
    """(`unexplained` document or None, the noise floor, the whiteness test) of a model whose
    predictions `pred` have normalised error `error`; with `propose`, the missing term's form
    is looked for too (otherwise its `proposal` is None)."""
    weighted = (pred - series.y[wins.samples()]) / spread
    floors = residuals.channel_floors(series, model, wins, spread)
    floor = float(np.sqrt((floors ** 2).sum() / 4.0))
    white = residuals.whiteness(weighted[:, -1, :], channels=series.measured_names)
    if ux.predicts_to_floor(error, floor, white["white"]):
        return None, floor, white
    ratio = np.sqrt((weighted ** 2).reshape(-1, 4).sum(axis=0)) / np.maximum(floors, 1e-300)
    return ux.analyse(series, model, wins, pred, ratio, propose=propose), floor, white


def with_model_effects(config, model: CraneModel):
    """The parameter file with `model`'s effects, at their values, as its `effects` section."""
    return dataclasses.replace(config, effects={spec.label: dict(spec.values)
                                                for spec in model.effects})


def file_values_check(series: Series, model: CraneModel, horizon_s: float) -> dict | None:
    """calibrate.file_values_check of the model as it stands (the parameter file with the
    model's fitted effects), judged by the criterion of the effects; None for a model with
    user terms (a parameter file holds effects only) or a drive type of the file's own."""
    user = (terms.PREFIX, sensor_terms.PREFIX)
    if any(spec.label.startswith(user) for spec in model.effects):
        return None
    check = calibrate.file_values_check(
        calibrate.with_config(series, with_model_effects(series.config, model)), horizon_s)
    if check is None:
        return None
    check["significant"] = bool(check["changed"] and check["error_reduction"] >= dg.MIN_REDUCTION
                                and min(check["fold_reductions"]) >= dg.MIN_FOLD_REDUCTION
                                and check["paired_t"] >= dg.MIN_T)
    return check


def _verdict(docs: list[dict], error: float, floor: float, white: dict, horizon_s: float,
             missing: dict | None, file_values: dict | None = None) -> str:
    """The verdict in words; only a model that predicts to the noise floor (missing is None)
    is said to leave nothing but sensor noise."""
    significant = [d for d in docs if d["significant"]]
    level = f"{error / floor:.1f}× the sensor-noise floor ({floor:.4f})"
    implausible = _implausible_text(docs, significant)
    errors = f"the {horizon_s:g} s-ahead prediction errors are " + \
        ("white" if white["white"] else "not white")
    if not significant:
        if missing is None:
            return (f"no effect is significant: {errors}, and the model predicts to {level}; "
                    f"what remains is the sensor noise and the restart error it causes"
                    + implausible)
        if _file_values_first(file_values, missing):
            return (_file_values_text(file_values) + ": calibrate first (`antiswing model "
                    "calibrate REC.csv --out CRANE.json`), then diagnose with --config "
                    f"CRANE.json; no effect of the vocabulary is significant, and the model "
                    f"as it stands predicts to {level}; {_unexplained_text(missing)}"
                    + implausible)
        rival = ("; " + _file_values_text(file_values) + ", less than the proposed term"
                 if file_values and file_values["significant"] else "")
        return (f"no effect of the vocabulary is significant, yet an effect the model does not "
                f"contain is missing: {errors} and the model predicts to {level} "
                f"(above {ux.FLOOR_MULTIPLE:g}× is not noise); {_unexplained_text(missing)}"
                + rival + implausible)
    top = significant[0]
    name = top["effect"] + (f":{top['axis']}" if top["axis"] else "")
    text = (f"missing: {name} removes {100 * top['error_reduction']:.0f} % of the error on "
            f"held-out data ({top['evidence']})")
    if top.get("lookalikes"):
        text += f"; it predicts as well as {', '.join(top['lookalikes'])}: {top['tell_apart'][0]}"
        text += _comparison_text(top.get("whole_fit_comparison", []))
    return text + f"; the model as it stands predicts to {level}" + implausible


def _comparison_text(compared: list[dict]) -> str:
    """How the leader fared against its look-alikes fitted on the whole recording."""
    if not compared:
        return ""
    parts = [f"{c['effect']} (paired t {c['paired_t']:.1f})" if c["paired_t"] is not None
             else c["effect"] for c in compared]
    return (f"; fitted on the whole recording it predicts better than {', '.join(parts)}, "
            f"so it is named first")


def _implausible_text(docs: list[dict], significant: list[dict]) -> str:
    """The candidates that would remove more error than the best significant one (or than
    significance needs) but only with a value no crane has: the model is wrong elsewhere."""
    floor = significant[0]["error_reduction"] if significant else dg.MIN_REDUCTION
    helped = [d for d in docs if not d["plausible"] and d["error_reduction"] >= floor]
    if not helped:
        return ""
    return (f"; not named, though it removes {100 * helped[0]['error_reduction']:.0f} % of the "
            f"error: {helped[0]['implausible']}")


def _file_values_first(check: dict | None, missing: dict) -> bool:
    """The parameter file's values are the better explanation: significant, and removing more
    held-out error than the proposed term (or there is none)."""
    if not (check and check["significant"]):
        return False
    proposal = (missing.get("proposal") or {}).get("error_reduction")
    return proposal is None or check["error_reduction"] > proposal


def _file_values_text(check: dict) -> str:
    changes = ", ".join(f"{name} {c['file']:.4g} → {c['fitted']:.4g}"
                        for name, c in check["changed"].items())
    return (f"the parameter file's own values may be what is wrong: refitted on half the "
            f"windows they remove {100 * check['error_reduction']:.0f} % of the error on the "
            f"other half ({changes})")


def _unexplained_text(missing: dict) -> str:
    return (f"the largest part is in {missing['channel']} "
            f"({missing['times_floor']:.1f}× that channel's floor), following "
            f"{', '.join(missing['depends_on'][:3]) or 'no single variable'}: "
            f"{missing['signature']}")


def fit_document(series: Series, specs: Sequence[EffectSpec],
                 horizon_s: float = DEFAULT_HORIZON_S, progress: Progress = None) -> dict:
    """`model fit`: parameters with standard errors, the new fit, and the error ladder.

    Parameters
    ----------
    series : Series
        The recording, validated (`series.load`, `series.from_columns`).
    specs : sequence of EffectSpec
        Effects to add to the parameter file's model, fitted on the whole recording first
        (`model_specs("NAME[:AXIS],...")`); at least one (a fit needs
        something to fit).
    horizon_s : float
        The prediction horizon [s]: the recording is cut into windows this long, each
        predicted from its measured start.
    progress : callable(str) or None
        Told what is being done (a CLI's progress line); None: nothing is said.

    Returns
    -------
    dict
        `model`, `horizon_s`, `params` (each effect's values with standard errors),
        `fit_percent`, `rms`, `normalised_error` of the fitted model, and `ladder` (see
        `ladder`).
    """
    model, params = fitted_model(series, specs, horizon_s, progress)
    summary, _ = _prediction_summary(series, model, horizon_s)
    return {"model": model.labels, "horizon_s": horizon_s, "params": params,
            "fit_percent": summary["fit_percent"], "rms": summary["rms"],
            "normalised_error": summary["normalised_error"],
            "ladder": ladder(series, specs, horizon_s, progress, np.array(
                [params[name]["value"] for name in Free(tuple(specs)).names])),
            **({"recordings": _recordings(series, model, horizon_s)}
               if series.part is not None else {})}


def ladder(series: Series, specs: Sequence[EffectSpec], horizon_s: float,
           progress: Progress = None, start: np.ndarray | None = None) -> list[dict]:
    """Base → +effect → +effect …: held-out fit percent and error at each step (each step's
    effects fitted on one fold of windows and scored on the other).

    Parameters
    ----------
    series : Series
        The recording, validated (`series.load`, `series.from_columns`).
    specs : sequence of EffectSpec
        Effects to add to the parameter file's model, added one at a time, in this
        order.
    horizon_s : float
        The prediction horizon [s]: the recording is cut into windows this long, each
        predicted from its measured start.
    progress : callable(str) or None
        Told what is being done (a CLI's progress line); None: nothing is said.
    start : ndarray or None
        θ of all `specs` fitted together, where each step's fit starts (from the plain
        starts, effects fitted together can trade off into a false valley, see
        diagnose.fit_in_order); None: the plain starts.

    Returns
    -------
    list of dict
        One step per model, the base first: `model` (labels), `fit_percent` per channel and
        `normalised_error`, both on windows the step's effects were not fitted on.
    """
    base = base_model(series, specs)
    wins = windows(series, horizon_s)
    spread = channel_spread(series, wins)
    measured = series.y[wins.samples()].reshape(-1, 4)
    base_sse, base_pred = dg.base_scores(series, base, wins, spread)
    steps = [{"model": base.labels, "fit_percent": _fit(series, measured, base_pred),
        "normalised_error": normalised_error(base_sse.sum())}]
    for k in range(1, len(specs) + 1):
        if progress:
            progress(f"ladder step {k}/{len(specs)}")
        first = None if start is None else start[:len(Free(tuple(specs[:k])).names)]
        scored = dg.cross_validate(series, base, tuple(specs[:k]), wins, spread, base_sse,
                                   start=first)
        steps.append({"model": base.labels + [s.label for s in specs[:k]],
                      "fit_percent": _fit(series, measured, scored.predictions),
                      "normalised_error": normalised_error(scored.held_out_sse.sum())})
    return steps


def follow_advice(series: Series, specs: Sequence[EffectSpec] = (),
                  horizon_s: float = DEFAULT_HORIZON_S, progress: Progress = None) -> dict:
    """`model diagnose --auto`: diagnose, add the top significant effect, again (ident/auto)."""
    from antiswing.ident import auto  # auto builds on this module's diagnose

    return auto.follow(series, specs, horizon_s, progress)


def ladder_document(series: Series, specs: Sequence[EffectSpec],
                    horizon_s: float = DEFAULT_HORIZON_S, progress: Progress = None) -> dict:
    """The error ladder alone: base, then one listed effect more at each step."""
    return {"model": base_model(series, specs).labels + [s.label for s in specs],
            "horizon_s": horizon_s, "steps": ladder(series, specs, horizon_s, progress)}


MAX_REPLAY_SAMPLES = 3000   # a page plots and replays this many samples without effort
WORST_SHOWN = 5


def predict_document(series: Series, specs: Sequence[EffectSpec] = (),
                     horizon_s: float = DEFAULT_HORIZON_S, progress: Progress = None) -> dict:
    """What a plot or a 3D replay draws: the measured channels, the model's prediction of each
    horizon window restarted from its measured start state (joined into one trace: it jumps
    back to the measurement at every window start; null where no window covers a sample), the
    worst windows (the error of each as `compare`'s error_over_time has it) and the free run.
    Every `decimation`-th sample, at most MAX_REPLAY_SAMPLES."""
    model, params = fitted_model(series, specs, horizon_s, progress)
    summary, (wins, _, sse, pred) = _prediction_summary(series, model, horizon_s)
    joined = np.full_like(series.y, np.nan)
    joined[wins.samples()] = pred
    joined[wins.starts] = series.y[wins.starts]   # after: a window's last sample is the next's start
    try:
        free = free_run(series, model)
    except IdentificationError:
        free = None
    step = max(1, math.ceil(len(series) / MAX_REPLAY_SAMPLES))

    def channels(values: np.ndarray) -> dict:
        return {c: values[::step, i].tolist() for i, c in enumerate(CHANNELS)}

    # each window's error scaled like error_over_time: the normalised error of a recording
    # made of windows like it
    per_window = np.sqrt(sse / 4.0 * len(sse))
    order = np.argsort(sse)[::-1][:WORST_SHOWN]
    t = series.t[::step].tolist()
    return {"model": model.labels, "horizon_s": horizon_s, "decimation": step, "t": t,
            "L": series.L[::step].tolist(), "measured": channels(series.y),
            "predicted": channels(joined),
            "window_starts_s": series.t[wins.starts].tolist(),
            "worst_windows": [{"start_s": float(series.t[wins.starts[i]]),
                               "end_s": float(series.t[wins.starts[i] + wins.length]),
                               "error": float(per_window[i])} for i in order],
            "fit_percent": summary["fit_percent"], "rms": summary["rms"],
            "normalised_error": summary["normalised_error"],
            "free_run": None if free is None else {"t": t, **channels(free)},
            **({"params": params} if params else {})}


OPERATIONS = {"compare": compare, "diagnose": diagnose, "fit": fit_document,
              "auto": follow_advice, "ladder": ladder_document, "predict": predict_document}


def on_recording(action: str, path, model: str | Sequence[str] = "", horizon_s: float = DEFAULT_HORIZON_S,
                 config=None, progress: Progress = None) -> dict:
    """One workbench operation on a stored recording (what the CLI and the daemon call).

    Parameters
    ----------
    action : {"compare", "diagnose", "fit"}
        The operation (`compare`, `diagnose`, `fit_document`).
    path : str or Path
        The recording's CSV (docs/formats.md §2); its sidecar gives the crane
        (`on_recordings` takes several).
    model : str
        Effects to add and fit, "NAME[:AXIS],..." (docs/formats.md §4); "" for none (fit
        needs at least one).
    horizon_s : float
        The prediction horizon [s], at least one sample and at most half the recording.
    config : CraneConfig or None
        Crane parameters that replace the sidecar's; None: the sidecar's.
    progress : callable(str) or None
        Told what is being done.

    Returns
    -------
    dict
        The action's document (docs/formats.md §3), as `compare`, `diagnose` or
        `fit_document` return it.

    Raises
    ------
    InputError
        A bad argument, named (action, model, horizon_s).
    RecordingError, IdentificationError
        A recording that cannot be read, or that the workbench cannot use (too short,
        nothing moves, no crane parameters).
    """
    return on_recordings(action, [path], model, horizon_s, config, progress)


@dataclasses.dataclass(frozen=True)
class Outcome:
    """A workbench operation's document, with what it was computed from: each recording as
    read (`recordings`, in the order given) and the model's effects (`specs`), for a caller
    that draws the pictures (`model … --plots`) without reading the recordings again."""

    document: dict
    recordings: list[Series]
    specs: list[EffectSpec]


def on_recordings(action: str, paths: Sequence, model: str = "",
                  horizon_s: float = DEFAULT_HORIZON_S, config=None,
                  progress: Progress = None) -> dict:
    """A workbench operation on one or several recordings of one crane (read with `config`,
    else the first one's sidecar). Several are joined (series.join) and cross-validated
    across: each candidate effect is fitted on some recordings and scored on the others."""
    return run_on_recordings(action, paths, model, horizon_s, config, progress).document


def run_on_recordings(action: str, paths: Sequence, model: str = "",
                      horizon_s: float = DEFAULT_HORIZON_S, config=None,
                      progress: Progress = None) -> Outcome:
    """`on_recordings`, with the recordings as read and the model's effects beside the
    document."""
    if not paths:
        raise InputError("no recording given")
    if action not in OPERATIONS:
        raise InputError(f"action must be one of {', '.join(OPERATIONS)}, got {action!r}")
    if action == "fit" and not "".join([model] if isinstance(model, str) else model or ()
                                       ).strip():
        raise InputError("fit needs a model: the effects to fit, NAME[:AXIS],...")
    each, specs = _loaded(paths, model, horizon_s, config)
    document = OPERATIONS[action](sr.join(each, [str(path) for path in paths]), specs,
                                  float(horizon_s), progress)
    for path, entry in zip(paths, document.get("recordings", [])):
        entry["path"] = str(path)
    return Outcome(document, each, specs)


def prepared(paths: Sequence, model: str, horizon_s: float,
             config=None) -> tuple[Series, list[EffectSpec]]:
    """The recordings as one series (joined when several) and the model's effects, once both
    are known to be usable with this horizon (InputError naming the argument,
    IdentificationError for the data)."""
    each, specs = _loaded(paths, model, horizon_s, config)
    return sr.join(each, [str(path) for path in paths]), specs


def _loaded(paths: Sequence, model: str, horizon_s: float,
            config=None) -> tuple[list[Series], list[EffectSpec]]:
    """Each recording read (all with the first one's parameter file, or `config`) and checked
    against the horizon, and the model's effects."""
    if not (isinstance(horizon_s, (int, float)) and math.isfinite(horizon_s) and horizon_s > 0):
        raise InputError(f"horizon_s must be a positive number of seconds, got {horizon_s!r}")
    specs = model_specs(model)
    first = load(paths[0], config)
    # one crane: every recording is read with the same parameter file
    each = [first] + [load(path, first.config) for path in paths[1:]]
    for path, series in zip(paths, each):
        _require_motion(series, f"{path}: " if len(paths) > 1 else "")
        if round(horizon_s / series.dt) < SMOOTH_WINDOW:
            # the residual analysis differentiates each window's errors with the same
            # SMOOTH_WINDOW-sample filter as the rates: a shorter window has nothing to filter
            raise InputError(f"horizon_s = {horizon_s:g} s is shorter than the "
                             f"{SMOOTH_WINDOW} samples ({SMOOTH_WINDOW * series.dt:g} s) the "
                             "workbench smooths over")
        if 2 * horizon_s > series.duration:
            raise InputError(f"horizon_s = {horizon_s:g} s leaves fewer than two windows in "
                             f"{series.duration:.1f} s of recording"
                             + (f" ({path})" if len(paths) > 1 else ""))
    return each, specs


def learnt_parameters(path, model: str | Sequence[str], horizon_s: float = DEFAULT_HORIZON_S,
                      progress: Progress = None) -> dict:
    """A parameter file learnt from a recording: the recording's own (its sidecar's) with the
    model's effects fitted and written into its `effects` section, as `parameters`; the fitted
    values with their standard errors and the fit they give beside it."""
    if not "".join([model] if isinstance(model, str) else model or ()).strip():
        raise InputError("model: give the effects to fit, NAME[:AXIS],...")
    series, specs = prepared([path], model, horizon_s)
    fitted, params = fitted_model(series, specs, horizon_s, progress)
    summary, _ = _prediction_summary(series, fitted, horizon_s)
    learnt = dataclasses.replace(with_model_effects(series.config, fitted), recording={})
    return {"parameters": learnt.to_dict(), "model": fitted.labels, "fitted": params,
            "fit_percent": summary["fit_percent"],
            "normalised_error": summary["normalised_error"]}


MOTION_COUNTS = 20  # encoder counts: less than this on every channel is a crane at rest


def _require_motion(series, where: str = "") -> None:
    """Refuse a recording in which nothing moved: no physics can be compared or fitted."""
    resolution = np.array([encoder_resolutions()[c] for c in ("x", "gamma", "phi", "theta")])
    travel = np.ptp(series.y, axis=0)
    if np.all(travel < MOTION_COUNTS * resolution):
        raise IdentificationError(
            f"{where}nothing moves in this recording (every channel varies by fewer than "
            f"{MOTION_COUNTS} encoder counts): there is no motion to compare the model with")


def effects_document() -> dict:
    """The effect vocabulary: names, axes, physics, parameters with units and bounds."""
    return {"effects": [effect.describe() for effect in registry().values()]}
