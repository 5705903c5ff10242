"""`model calibrate`: the base model's own parameters fitted to recordings by prediction error.

Calibration comes before diagnosis: a parameter file's wrong motor gain or friction otherwise
shows up in `diagnose` as some missing effect. The fit is the workbench's own: an equation-error
Gauss-Newton start (exact where friction enters linearly), then `least_squares` on the
normalised multi-step prediction error over the horizon windows of every recording at once
(joint: one crane, several runs), standard errors s²(JᵀJ)⁻¹ over one piece of evidence per
window and moving channel. Channels that do not move (a planar rig's γ and θ) are left out of
the fit. A parameter the data cannot determine is kept at the parameter file's value and
reported with the reason (`base_params.unobservable`, `weakly_determined`).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Sequence

import numpy as np
from scipy.stats import chi2

from antiswing.config import CraneConfig
from antiswing.errors import IdentificationError
from antiswing.ident.base_params import (AXES, CONSISTENT, NOT_FITTED, BaseFree, BaseParam,
                                         base_params, consistent_with_start, direction_notes,
                                         measures_cable, moving_channels, one_way_notes,
                                         speed_range_notes, unobservable, weakly_determined)
from antiswing.ident.diagnose import fold_of, paired_t, reduction
from antiswing.ident.drives import (DRIVE_EFFECTS, DRIVES, Choice, drive_builder, implausible,
                                    not_used, without_drive_effects)
from antiswing.ident.fitting import equation_system, refine, solve_equation_step, spread_out
from antiswing.ident.objective import Objective, channel_spread, normalised_error
from antiswing.ident.predict import (DEFAULT_HORIZON_S, Windows, channel_dict, fit_percent,
                                     predict_windows, windows)
from antiswing.ident.series import Series
from antiswing.sim.crane_model import CraneModel

if TYPE_CHECKING:   # the workbench module pulls in sympy (user terms): half a second at start
    from antiswing.ident.workbench import Progress

# At most this many windows per recording, evenly spread: a minute of excitation at 1 s, and
# the cost then stops growing with a recording's length.
MAX_WINDOWS = 60
DRIVE_WINDOWS = 30      # per recording while drive types compete (half of them each fold)
EQUATION_STEPS = 3      # Gauss-Newton on the equation error: motor gain × friction is bilinear
MAX_EVALUATIONS = 20    # least_squares evaluations (each one batched Jacobian)
HELD_FOR_DRIVES = ("crane.load_mass_kg",)   # at the file's value while drive types compete
# Estimates each within its error bar of the file's value are held there together only when
# the refit without them predicts as well as chance allows: Δχ² below this level of χ²(k).
JOINT_LEVEL = 0.95


class _Recording(Objective):
    """One recording's prediction error with the base parameters of `free` as θ; channels
    that never move get no weight (their fit percent is undefined)."""

    def __init__(self, series: Series, free: BaseFree, horizon_s: float,
                 fold: int | None = None):
        # the drive types compete on fewer windows: their held-out ranking needs less
        # evidence than the final fit's standard errors
        wins = spread_out(windows(series, horizon_s),
                          MAX_WINDOWS if fold is None else DRIVE_WINDOWS)
        if fold is not None:   # half the windows, interleaved (diagnose's folds)
            count = len(wins.starts)
            wins = Windows(wins.starts[fold_of(count) == fold], wins.length)
            if not wins.starts.size:
                raise IdentificationError(
                    f"a recording has {count} window(s) of {horizon_s:g} s without a gap: too "
                    f"few to compare drive types on held-out windows; calibrate on a longer "
                    f"recording or with a shorter --horizon")
        spread = np.where(moving_channels(series), channel_spread(series, wins), np.inf)
        super().__init__(series, CraneModel.from_config(series.config), free, wins, spread)
        self.evidence = len(wins.starts) * int(moving_channels(series).sum())

    def model(self, theta: np.ndarray) -> CraneModel:
        return self.free.model(theta)


class _Joint:
    """Several recordings' objectives as one, for `fitting.refine` (residuals side by side)."""

    def __init__(self, parts: Sequence[_Recording]):
        self.parts, self.free = list(parts), parts[0].free
        self.evidence = sum(part.evidence for part in parts)

    def residuals(self, thetas: np.ndarray) -> np.ndarray:
        return np.concatenate([part.residuals(thetas).reshape(len(thetas), -1)
                               for part in self.parts], axis=1)

    def cost(self, thetas: np.ndarray) -> np.ndarray:
        """(B,) summed weighted squared error (Σ over recordings of Σ_c NRMSE_c²)."""
        return sum(part.window_sse(thetas).sum(axis=1) for part in self.parts)


def _equation_start(joint: _Joint, theta: np.ndarray) -> np.ndarray:
    """Gauss-Newton steps on the acceleration error of all recordings stacked."""
    for _ in range(EQUATION_STEPS):
        systems = [equation_system(part.series, part, theta) for part in joint.parts]
        theta = solve_equation_step(joint.free, theta, np.vstack([J for J, _ in systems]),
                                    np.concatenate([r for _, r in systems]))
    return theta


def _uncertainty(joint: _Joint, J: np.ndarray, cost: float) -> tuple[np.ndarray, np.ndarray]:
    """Standard errors and the correlation matrix of the estimates, s²(JᵀJ)⁻¹."""
    n = J.shape[1]
    s2 = cost / max(joint.evidence - n, 1)
    # a parameter the predictions do not depend on at all (a servo's trolley does not feel the
    # load) has a zero column: rounding would give it a tiny, meaningless variance
    norms = np.linalg.norm(J, axis=0)
    seen = norms > 1e-9 * max(float(norms.max(initial=0.0)), 1e-300)
    C = np.zeros((n, n))
    C[np.ix_(seen, seen)] = np.linalg.pinv(J[:, seen].T @ J[:, seen])
    diag = np.clip(np.diag(C), 0.0, None)
    with np.errstate(divide="ignore", invalid="ignore"):
        correlation = np.nan_to_num(C / np.sqrt(np.outer(diag, diag)))
    # a direction JᵀJ cannot see (zero diagonal) has no standard error: infinity, not zero
    stderr = np.where(diag > 0, np.sqrt(diag * s2), np.inf)
    return stderr, correlation


@dataclasses.dataclass
class _Fit:
    free: BaseFree
    theta: np.ndarray
    stderr: np.ndarray
    weak: dict       # name -> reason, for every weakly determined estimate
    kept: dict       # name -> reason, for those of them the data does not tell from the file's
    cost: float = float("nan")   # the summed weighted squared prediction error at theta
    evidence: int = 0            # independent pieces of evidence (windows × moving channels)


def _fit(series: Sequence[Series], config: CraneConfig, params: Sequence[BaseParam],
         horizon_s: float, progress: Progress, fold: int | None = None,
         evaluations: int = MAX_EVALUATIONS, hint: dict | None = None) -> _Fit:
    """Equation-error start, then least_squares on the prediction error; `hint` (name ->
    value, a fit of the same drive on half the windows) is a further start."""
    free = BaseFree(config, tuple(params))
    joint = _Joint([_Recording(s, free, horizon_s, fold) for s in series])
    if progress:
        progress(f"calibrating {', '.join(free.names)} on {len(series)} recording(s)"
                 + ("" if fold is None else f" (fold {fold})"))
    start = free.values()
    linear = _equation_start(joint, start)
    starts = [start, linear] + ([np.array([hint.get(name, value) for name, value in
                                           zip(free.names, start)])] if hint else [])
    costs = joint.cost(np.stack(starts))
    theta, J = refine(joint, starts[int(np.argmin(costs))], evaluations)
    cost = float(joint.cost(theta[None])[0])
    if progress:
        progress(f"prediction error {costs[0]:.4g} -> {cost:.4g} (equation-error start "
                 f"{costs[1]:.4g})")
    stderr, correlation = _uncertainty(joint, J, cost)
    weak = weakly_determined(free.names, theta, stderr, free.floor, correlation)
    same = consistent_with_start(theta, stderr, start)
    kept = {name: reason + "; the parameter file's value is within the error bar"
            for name, reason in weak.items() if same[free.names.index(name)]}
    return _Fit(free, theta, stderr, weak, kept, cost, joint.evidence)


def _held_together_costs(full: _Fit, restricted: _Fit) -> float | None:
    """Δχ² of holding the kept estimates at the file's values together, when that costs more
    than chance allows (χ²(k) at JOINT_LEVEL), else None. Each estimate may lie within its own
    error bar of the file's value while correlated ones (a back-EMF and a viscous friction that
    only their sum determines) are far from it together."""
    k = len(full.theta) - len(restricted.theta)
    s2 = full.cost / max(full.evidence - len(full.theta), 1)
    excess = (restricted.cost - full.cost) / s2
    return excess if excess > chi2.ppf(JOINT_LEVEL, k) else None


def _observable(series: Sequence[Series], config: CraneConfig, kind: str
                ) -> tuple[list[BaseParam], dict[str, str]]:
    """The drive type's parameters the data can show, and why the others cannot."""
    every = base_params(config, drive_builder(kind, series))
    kept = unobservable(series, every)
    if kind == "velocity_servo":   # the swing equations hold no mass; the servo ignores it
        kept.setdefault("crane.load_mass_kg", "not used: a velocity-servo drive's inner loop "
                        "sets the motion whatever the load's swing pushes, and the swing "
                        "equations hold no mass")
    free = [p for p in every if p.name not in kept]
    if not free:
        raise IdentificationError("nothing to calibrate: " + "; ".join(sorted(set(kept.values()))))
    return free, kept


def held_out_error(series: Sequence[Series], config: CraneConfig, kind: str, horizon_s: float,
                   progress: Progress = None) -> tuple[float, dict, str | None]:
    """Normalised prediction error on half the windows of drive type `kind` fitted on the
    other half (the first round of fit_base: what the data does not show is not fitted), that
    fit (name -> value) and why its values are physically impossible (None when they are not)."""
    free, _ = _observable(series, config, kind)
    # with the file's (weighed) masses: a force drive whose load seems weightless to the
    # trolley is exactly a velocity servo, so a free mass ratio could not tell the two apart
    free = [p for p in free if p.name not in HELD_FOR_DRIVES]
    result = _fit(series, config, free, horizon_s, progress, fold=0,
                  evaluations=MAX_EVALUATIONS // 2)
    test = _Joint([_Recording(s, result.free, horizon_s, fold=1) for s in series])
    return (normalised_error(float(test.cost(result.theta[None])[0]) / len(series)),
            dict(zip(result.free.names, result.theta)),
            implausible(series, result.free.config_at(result.theta)))


def file_values_check(series: Series, horizon_s: float) -> dict | None:
    """Whether the parameter file's own values are what a model fails on: the base parameters
    of a force drive fitted on one half of the windows and scored on the other, both ways,
    against the file's values on the same windows (diagnose's cross-validation). None when the
    file names a drive type of its own (calibrate chooses among them) or nothing can be fitted.

    A wrong load mass or motor gain otherwise reads to `diagnose` as an unknown force that no
    effect explains; but calibration can also soak up a missing effect (a cable's quadratic
    drag raises the viscous term), so the check is weighed beside the effects, not before."""
    config = series.config
    if any(label.partition(":")[0] in DRIVE_EFFECTS for label in config.effects):
        return None
    try:
        free, _ = _observable([series], config, "force")
    except IdentificationError:
        return None
    file_sse, fitted_sse, fitted = [], [], []
    for fold in (0, 1):
        result = _fit([series], config, free, horizon_s, None, fold=fold,
                      evaluations=MAX_EVALUATIONS // 2)
        test = _Recording(series, result.free, horizon_s, fold=1 - fold)
        sse = test.window_sse(np.stack([result.free.values(), result.theta]))
        file_sse.append(sse[0])
        fitted_sse.append(sse[1])
        fitted.append(result)
    before, after = np.concatenate(file_sse), np.concatenate(fitted_sse)
    return {"error_reduction": reduction(after, before), "paired_t": paired_t(after, before),
            "fold_reductions": [reduction(a, b) for a, b in zip(fitted_sse, file_sse)],
            "changed": _changed(fitted)}


def _changed(fits: Sequence[_Fit]) -> dict:
    """name -> the file's value and the two folds' mean, for the estimates both folds move
    away from the file's value by more than CONSISTENT standard errors."""
    start = fits[0].free.values()
    moved = np.all([np.abs(f.theta - start) > CONSISTENT * f.stderr for f in fits], axis=0)
    return {name: {"file": float(start[i]),
                   "fitted": float(np.mean([f.theta[i] for f in fits]))}
            for i, name in enumerate(fits[0].free.names) if moved[i]}


def choose_drive(series: Sequence[Series], config: CraneConfig, horizon_s: float,
                 progress: Progress = None, kinds: Sequence[str] = DRIVES) -> Choice:
    """The drive type that predicts held-out windows best with physically possible values
    (drives.Choice.of), with its fit on the first half of the windows (a start for the fit on
    all)."""
    fits = {kind: held_out_error(series, config, kind, horizon_s, progress) for kind in kinds}
    errors = {kind: error for kind, (error, _, _) in fits.items()}
    if progress:
        progress("held-out error by drive type: " + ", ".join(f"{k} {v:.4g}"
                                                             for k, v in errors.items()))
    choice = Choice.of(errors, {kind: why for kind, (_, _, why) in fits.items() if why})
    return dataclasses.replace(choice, hint=fits[choice.kind][1])


def _kept_as_fitted(result: _Fit, excess: float, progress: Progress) -> _Fit:
    """The fit with the estimates it would have held at the file's values kept as fitted
    (they were determined together), each said poorly determined, with the Δχ² why."""
    why = (f"; {', '.join(result.kept)} held at the parameter file's values together predict "
           f"the recordings worse than chance allows (Δχ² = {excess:.3g} for "
           f"{len(result.kept)} parameters)")
    if progress:
        progress("kept as fitted: " + why[2:])
    weak = {name: reason + (why if name in result.kept else "")
            for name, reason in result.weak.items()}
    return dataclasses.replace(result, weak=weak, kept={})


def fit_base(series: Sequence[Series], horizon_s: float = DEFAULT_HORIZON_S,
             progress: Progress = None, kind: str = "force",
             config: CraneConfig | None = None, hint: dict | None = None
             ) -> tuple[_Fit, dict[str, str]]:
    """The fitted base parameters of drive type `kind` and, by name, why the others are kept
    at the file's values: what the data does not show is never fitted; what a fit leaves
    undetermined, and the data cannot tell from the file's value, is refitted without —
    unless, held at the file's values together, those estimates predict worse than chance."""
    config = config or series[0].config
    free, kept = _observable(series, config, kind)
    result = _fit(series, config, free, horizon_s, progress, hint=hint)
    if result.kept:
        free = [p for p in free if p.name not in result.kept]
        if progress:
            progress(f"refitting without {', '.join(result.kept)} (not determined)")
        if not free:
            kept.update(result.kept)
            return dataclasses.replace(result, theta=result.free.values()), kept
        refit = _fit(series, config, free, horizon_s, progress,
                     hint=dict(zip(result.free.names, result.theta)))
        excess = _held_together_costs(result, refit)
        if excess is not None:
            return _kept_as_fitted(result, excess, progress), kept
        kept.update(result.kept)
        result = refit
        # still undetermined after that: keep the file's value (no third round)
        kept.update(result.kept)
        result.theta = np.array([p.start if p.name in result.kept else v
                                 for p, v in zip(result.free.params, result.theta)])
    return result, kept


def with_config(series: Series, config: CraneConfig) -> Series:
    """The recording as it loads with another parameter file (its nominal cable length)."""
    length = series.L if measures_cable(series) else np.full_like(series.L,
                                                                   config.crane.cable_length_m)
    return dataclasses.replace(series, config=config, L=length)


def fit_percents(series: Sequence[Series], config: CraneConfig, horizon_s: float
                 ) -> tuple[dict, list[dict]]:
    """Fit percent of `model compare` with `config`, pooled over the recordings and each."""
    measured, predicted, each = [], [], []
    for s in series:
        s = with_config(s, config)
        wins = windows(s, horizon_s)
        pred = predict_windows(s, [CraneModel.from_config(config)], wins, strict=False)[0]
        measured.append(s.y[wins.samples()].reshape(-1, 4))
        predicted.append(pred.reshape(-1, 4))
        with np.errstate(invalid="ignore"):
            each.append(channel_dict(fit_percent(measured[-1], predicted[-1])))
    with np.errstate(invalid="ignore"):
        pooled = fit_percent(np.vstack(measured), np.vstack(predicted))
    return channel_dict(pooled), each


def _params_document(config: CraneConfig, result: _Fit, kept: dict, kind: str,
                     series: Sequence[Series]) -> dict:
    fitted = dict(zip(result.free.names, zip(result.theta, result.stderr)))
    out = {}
    for axis in AXES:
        for name, reason in not_used(kind, config, axis).items():
            out[name] = {"value": _file_value(config, name), "stderr": None,
                         "identified": False, "reason": reason}
    for param in base_params(config, drive_builder(kind, series)):
        if param.name in fitted and param.name not in kept:
            value, stderr = fitted[param.name]
            out[param.name] = {"value": float(value), "stderr": float(stderr),
                               "identified": True, "start": param.start}
            if param.name in result.weak:  # rejects the file's value, yet with a wide bar
                out[param.name]["reason"] = "poorly determined: " + result.weak[param.name]
        else:
            out[param.name] = {"value": param.start, "stderr": None, "identified": False,
                               "reason": kept[param.name]}
    for name, reason in NOT_FITTED.items():
        out[name] = {"value": _file_value(config, name), "stderr": None,
                     "identified": False, "reason": reason}
    return out


def _file_value(config: CraneConfig, name: str) -> float:
    section, *path = name.split(".")
    if section == "effects":
        return float(config.effects.get(path[0], {}).get(path[1], 0.0))
    data = config.to_dict()
    return float((data["crane"] if section == "crane" else data["friction"][path[0]])[path[-1]])


def mass_ratio(config: CraneConfig, params: dict) -> dict:
    """The load/trolley mass ratio the fit of the load mass stands for (the trolley mass is the
    file's: only the ratio acts on the trolley's equation)."""
    entry = params["crane.load_mass_kg"]
    trolley = config.crane.trolley_mass_kg
    return {"value": entry["value"] / trolley,
            "stderr": None if entry["stderr"] is None else entry["stderr"] / trolley,
            "identified": entry["identified"]}


def calibrate(series: Sequence[Series], horizon_s: float = DEFAULT_HORIZON_S,
              progress: Progress = None, drives: Sequence[str] = DRIVES
              ) -> tuple[CraneConfig, dict]:
    """The calibrated parameter file and calibrate's document (without "out"): the drive type
    of `drives` that predicts held-out windows best, its parameters fitted on every window.
    Every series must be loaded with the same parameter file (one crane)."""
    config = series[0].config
    candidate = without_drive_effects(config)
    choice = choose_drive(series, candidate, horizon_s, progress, drives)
    result, kept = fit_base(series, horizon_s, progress, choice.kind, candidate, choice.hint)
    identified = [i for i, name in enumerate(result.free.names) if name not in kept]
    theta = result.free.values()
    theta[identified] = result.theta[identified]
    calibrated = result.free.config_at(theta)
    before, before_each = fit_percents(series, config, horizon_s)
    after, after_each = fit_percents(series, calibrated, horizon_s)
    params = _params_document(config, result, kept, choice.kind, series)
    return calibrated, {
        "drive": choice.document(series, calibrated),
        "mass_ratio": mass_ratio(config, params),
        "params": params,
        "fit_percent_before": before,
        "fit_percent_after": after,
        "recordings": [{"fit_percent_before": b, "fit_percent_after": a}
                       for b, a in zip(before_each, after_each)],
        "not_identified": [name for name, entry in params.items() if not entry["identified"]],
        "notes": one_way_notes(series, kept) + speed_range_notes(series, params)
        + direction_notes([with_config(s, calibrated) for s in series], calibrated),
        "horizon_s": horizon_s,
    }
