"""Which effect is missing: fit each candidate, score it on windows it was not fitted on.

Cross-validation: the horizon windows are split into two interleaved folds (fold_of); each
candidate is fitted on one fold and scored on the other, and the other way round, so every
window is scored by a fit that never saw it. An extra parameter that only fits noise gains
nothing on unseen windows.

Significance (all must hold), with the held-out normalised error E = sqrt(Σ_c NRMSE_c² / 4):
  1. E falls by at least MIN_REDUCTION (10 %). On recordings without a hidden effect the
     best candidate's held-out reduction stays below 3 % (tests/ident/test_wb_diagnose.py
     checks it on two noise seeds): noise plus an extra parameter does not get near 10 %.
  2. Each fold on its own gains at least MIN_FOLD_REDUCTION (5 %): the gain is not one lucky
     half of the record.
  3. An F test of the held-out gain against the extra parameters gives p ≤ MAX_P (1e-3),
     counting one independent piece of evidence per window and channel (the residuals inside
     a window are strongly correlated, so samples would overstate the evidence).
A second significant candidate must then pay its way on top of the first (`_confirm`): a
missing effect's error leaks into others. It is fitted afresh with the first held at its
fitted values, not refined from its own fit alone, which took on part of the first's error.
Several effects are fitted in the order diagnose named them (`fit_in_order`): fitted together
from their plain starts they trade off into a false valley. With fitted effects in the model,
the leading candidates are scored again with those refitted along with them
(`_rescore_jointly`). Two candidates explain the data equally (look-alikes) when the better
one's per-window advantage over the other is not significant (paired t < MIN_T = 3) and
their reductions are within 20 %.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.stats import f as f_dist

from antiswing.ident import evidence, plausibility
from antiswing.ident.fitting import (MAX_FIT_WINDOWS, FitResult, best_starts, fit, informative,
                                     spread_out)
from antiswing.ident.objective import Free, Objective, channel_spread, normalised_error
from antiswing.ident.predict import channel_dict, Windows, fit_percent
from antiswing.ident.series import Series
from antiswing.ident.starts import physical_starts
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.effects import EffectSpec, make_spec, registry

MIN_REDUCTION = 0.10
MIN_FOLD_REDUCTION = 0.05
MAX_P = 1e-3
MIN_T = 3.0
MAX_CONFIRM = 3
LOOKALIKE_RATIO = 0.8
# In-sample squared-error gain below which a candidate is not refined: 5 % of the SSE is 2.5 %
# of the normalised error, a quarter of what significance needs.
SCREEN = 0.05
# Candidates whose held-out gain on top of the fitted model reaches this are scored again with
# the model's fitted effects refitted along with them (_rescore_jointly), the best MAX_JOINT.
JOINT_SCREEN = 0.05
MAX_JOINT = 4
# Look-alikes are compared fitted on this many windows spread over the recording
# (_settle_lookalikes): a 40 s stretch of excitation, the cost of two ordinary fits
WHOLE_FIT_WINDOWS = 40
# A fit's scan of parameters the Jacobian cannot see (fitting.polish) is judged on this many
# windows spread over its fold besides its own: a scan costs one evaluation, not a fit
SCAN_WINDOWS = 40


@dataclasses.dataclass
class Scored:
    """A candidate fitted on each fold and scored on the other."""

    spec: EffectSpec
    held_out_sse: np.ndarray      # (W,) per window, from the fit that did not see it
    predictions: np.ndarray       # (W, H, 4) held-out predictions
    theta: np.ndarray             # mean of the two fold fits
    stderr: np.ndarray
    reduction: float = 0.0
    t_stat: float = 0.0
    significant: bool = False
    fold_reductions: list = dataclasses.field(default_factory=list)
    p_value: float = 1.0
    lookalikes: list = dataclasses.field(default_factory=list)
    explained_by: str | None = None  # significant alone, but not on top of this one
    implausible: str | None = None   # helps only with a value no crane has (plausibility.py)
    # scored with the model's fitted effects refitted along with it: those effects at the
    # values of that joint fit (else empty: scored on top of the model as fitted)
    refitted: tuple = ()
    # look-alikes of as many parameters compared by a fit on the whole recording
    # (_settle_lookalikes): [(label, paired t of this one's advantage over it)]
    compared: list = dataclasses.field(default_factory=list)


def fold_of(count: int) -> np.ndarray:
    """Fold (0 or 1) of each of `count` windows: a golden-ratio (Sturmian) sequence, so both
    folds are interleaved over the whole record and neither locks onto the phase of a periodic
    excitation (plain alternation of 1 s windows sees one half of the 12 s period of the
    references (39), (41) only)."""
    return (np.floor(np.arange(count) * (np.sqrt(5.0) - 1.0)).astype(int) % 2)


def window_folds(series: Series, wins: Windows) -> np.ndarray:
    """Fold (0 or 1) of each window: by recording when several were joined (series.join:
    recording k's windows are fold k mod 2, so every candidate is fitted on some recordings and
    scored on the others), else interleaved within the one recording (fold_of)."""
    if series.part is not None and len(np.unique(series.part[wins.starts])) > 1:
        return series.part[wins.starts] % 2
    return fold_of(len(wins.starts))


def candidates(model: CraneModel, measured: tuple[str, ...] | None = None
               ) -> list[EffectSpec]:
    """Every effect and axis of the vocabulary that the model does not have yet; with
    `measured` (channel names), none on an axis no sensor measured (a planar rig's slew)."""
    present = set(model.labels)
    out = []
    for effect in registry().values():
        for axis in (effect.axes or (None,)):
            spec = make_spec(effect, axis, use="start")
            if measured is not None and axis is not None and axis not in measured:
                continue
            if spec.label not in present:
                out.append(spec)
    return out


def cross_validate(series: Series, base: CraneModel, specs: tuple[EffectSpec, ...],
                   wins: Windows, spread: np.ndarray, base_sse: np.ndarray,
                   screen: float = 0.0, start: np.ndarray | None = None) -> Scored:
    """Fit `specs` on each fold (its most informative windows by the base model's per-window
    error `base_sse`), predict the other; the held-out error of every window. The second
    fold's fit starts from the first's (the same physics, other windows); `start`, when given,
    is where the first fold's starts (fits of the same effects on other windows)."""
    fold = window_folds(series, wins)
    free = Free(specs)
    sse = np.empty(len(wins.starts))
    pred = np.empty((len(wins.starts), wins.length, 4))
    thetas, stderrs = [], []
    hints = physical_starts(series, base, free)
    fold_wins = [Windows(wins.starts[fold == k], wins.length) for k in (0, 1)]
    for k in (0, 1):
        train = informative(fold_wins[k], base_sse[fold == k])
        test = Windows(wins.starts[fold != k], wins.length)
        first = thetas[0] if thetas else start
        # parameters the Jacobian cannot see are scanned on windows spread over the fold too
        scan = Objective(series, base, free, Windows(np.union1d(
            train.starts, spread_out(fold_wins[k], SCAN_WINDOWS).starts), wins.length), spread)
        result = fit(series, Objective(series, base, free, train, spread), first, screen,
                     hints, scan)
        rows = np.flatnonzero(fold != k)
        pred[rows], sse[rows] = Objective(series, base, free, test, spread).evaluate(result.theta)
        thetas.append(result.theta)
        stderrs.append(result.stderr)
    return Scored(specs[0], sse, pred, np.mean(thetas, axis=0), np.max(stderrs, axis=0))


def base_scores(series: Series, base: CraneModel, wins: Windows, spread: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Per-window SSE and predictions of the model as it stands."""
    pred, sse = Objective(series, base, Free(()), wins, spread).evaluate(np.zeros(0))
    return sse, pred


def paired_t(better: np.ndarray, worse: np.ndarray) -> float:
    """t statistic of the per-window gain worse − better (windows as independent pieces)."""
    gain = worse - better
    spread = gain.std(ddof=1) / np.sqrt(len(gain))
    return float(gain.mean() / spread) if spread > 0 else (np.inf if gain.mean() > 0 else 0.0)


def reduction(sse: np.ndarray, base_sse: np.ndarray) -> float:
    return float(1.0 - np.sqrt(sse.sum() / base_sse.sum()))


def f_test_p(sse: np.ndarray, base_sse: np.ndarray, n_params: int) -> float:
    """p-value of the held-out gain against an extra-parameter F test, counting one piece of
    evidence per window and channel (residuals inside a window are correlated)."""
    pieces = 4 * len(sse)
    gain = base_sse.sum() - sse.sum()
    if gain <= 0:
        return 1.0
    dof = max(pieces - n_params, 1)
    return float(f_dist.sf(gain / n_params / (sse.sum() / dof), n_params, dof))


def _score(scored: Scored, base_sse: np.ndarray, fold: np.ndarray) -> None:
    scored.reduction = reduction(scored.held_out_sse, base_sse)
    scored.t_stat = paired_t(scored.held_out_sse, base_sse)
    scored.fold_reductions = [reduction(scored.held_out_sse[fold == k], base_sse[fold == k])
                              for k in (0, 1)]
    # a joint rescoring frees the refitted effects' parameters too: counted against it
    dof = len(scored.theta) + len(Free(scored.refitted).names)
    scored.p_value = f_test_p(scored.held_out_sse, base_sse, dof)
    scored.significant = bool(scored.reduction >= MIN_REDUCTION
                              and min(scored.fold_reductions) >= MIN_FOLD_REDUCTION
                              and scored.p_value <= MAX_P)


def _check_plausible(item: Scored, series: Series) -> None:
    """A candidate that helps only with a physically impossible value is no missing effect: the
    model is wrong elsewhere and the effect soaks up the error (plausibility.py)."""
    fitted = Free((item.spec,)).with_theta(item.theta)[0]
    item.implausible = plausibility.implausible(fitted, series)
    if item.implausible:
        item.significant = False


def _mark_lookalikes(ranked: list[Scored]) -> None:
    for i, first in enumerate(ranked):
        if not first.significant:
            continue
        for other in ranked[i + 1:]:
            if other.significant and other.reduction >= LOOKALIKE_RATIO * first.reduction \
                    and paired_t(first.held_out_sse, other.held_out_sse) < MIN_T:
                first.lookalikes.append(other.spec.label)
                other.lookalikes.append(first.spec.label)


def _whole_objective(series: Series, model: CraneModel, refit: tuple[EffectSpec, ...],
                     item: Scored, wins: Windows, spread: np.ndarray) -> Objective:
    """`item` and the model's fitted effects `refit` free, on windows spread over the record,
    not the worst ones: look-alikes are fitted and compared where the recording is, not where
    the model without them fails most."""
    every = Windows(wins.starts[::max(1, -(-len(wins.starts) // WHOLE_FIT_WINDOWS))],
                    wins.length)
    return Objective(series, _without(model, refit), Free((*refit, item.spec)), every, spread)


def _whole_fit(series: Series, objective: Objective, refit: tuple[EffectSpec, ...],
               item: Scored, shared: list[np.ndarray]) -> FitResult:
    """`item` fitted on the whole recording together with the model's fitted effects `refit`.
    Those effects start from their values in its joint rescoring, from each of `shared` (their
    values in the other look-alikes' rescorings) and from a cloud of points about the first
    (fitting.best_starts): with friction that sticks at reversals the prediction error is
    rough, and least squares stops in whichever dent it starts in (a delay started from its
    own joint values ended 20 % worse than from a start 2 % away)."""
    free = objective.free
    own = Free(item.refitted or refit).values()
    starts = [np.clip(np.concatenate([values, item.theta]), free.low, free.high)
              for values in [own, *shared]]
    best = best_starts(objective, starts)
    return fit(series, objective, best[0], hints=best[1:])


def _whole_fits(series: Series, model: CraneModel, refit: tuple[EffectSpec, ...],
                group: list[Scored], wins: Windows, spread: np.ndarray) -> dict:
    """id(item) -> per-window SSE of each of `group` fitted on the whole recording, scored on
    every window. The look-alikes share the model's effects, and where one's fit left those is
    a start for the others' too (a second round): on a 30 s recording with Stribeck friction
    and the 10 ms delay, the delay's fit stopped on a ledge of the friction's error 1.5× above
    the valley the lag's fit had found, and from there it ends 15 % below the lag."""
    objectives = {id(item): _whole_objective(series, model, refit, item, wins, spread)
                  for item in group}
    shared = [Free(item.refitted).values() for item in group if item.refitted]
    fits = {id(item): _whole_fit(series, objectives[id(item)], refit, item, shared)
            for item in group}
    n = len(Free(refit).names)
    for item in group if refit else ():
        own = fits[id(item)]
        starts = [np.concatenate([fits[id(other)].theta[:n], own.theta[n:]])
                  for other in group if other is not item]
        again = fit(series, objectives[id(item)], starts[0], hints=starts[1:])
        fits[id(item)] = min(own, again, key=lambda result: result.cost)
    rest = _without(model, refit)
    return {key: base_scores(series, rest.with_effects(result.specs), wins, spread)[0]
            for key, result in fits.items()}


def _settle_lookalikes(series: Series, model: CraneModel, refit: tuple[EffectSpec, ...],
                       ranked: list[Scored], wins: Windows, spread: np.ndarray,
                       progress=None) -> None:
    """Which of the leader and its look-alikes of as many parameters to name first: the one
    that predicts better when each is fitted on the whole recording (a non-nested comparison
    of models of equal size, Vuong's: the paired per-window difference of their errors).

    Held out, look-alikes differ by less than the noise of the fold fits themselves: with
    Stribeck friction and the 10 ms loop delay, the delay and a 10 ms motor lag each removed
    43 % of the error on top of Stribeck, the lag 1 % more, because each fold refitted the
    friction on ten windows and left it 2 % off, which the lag's rounder response covered a
    little better. Fitted on the whole recording both put the friction right, and the delay
    is the better of the two (on 30 and 60 s recordings, seeds 1-4, the delay fits 10-35 %
    better; with a hidden 10 ms lag instead, the lag, but on one seed of 30 s the two fitted
    within 2 % of each other from the truth itself: a tie the step test must settle). Only
    if both fits reach their valleys (_whole_fits). The held-out score stays each one's
    evidence against the model; this only orders look-alikes, each still names the other."""
    significant = [item for item in ranked if item.significant]
    if not significant or not significant[0].lookalikes:
        return
    top = significant[0]
    rivals = [item for item in significant[1:] if item.spec.label in top.lookalikes
              and len(item.theta) == len(top.theta)]
    if not rivals:
        return
    if progress:
        progress(f"comparing {top.spec.label} with {', '.join(r.spec.label for r in rivals)} "
                 "on the whole recording")
    sse = _whole_fits(series, model, refit, [top, *rivals], wins, spread)
    best = min([top, *rivals], key=lambda item: sse[id(item)].sum())
    for item in [top, *rivals]:
        if item is not best:
            t = paired_t(sse[id(best)], sse[id(item)])
            best.compared.append((item.spec.label, t))
            item.compared.append((best.spec.label, -t))
    if best is not top:
        ranked.remove(best)
        ranked.insert(ranked.index(top), best)


def _without(model: CraneModel, specs: tuple[EffectSpec, ...]) -> CraneModel:
    labels = {spec.label for spec in specs}
    return CraneModel(model.config, tuple(e for e in model.effects if e.label not in labels))


def on_top(model: CraneModel, leader: Scored) -> CraneModel:
    """`model` with the leader switched on at its fitted values (and the model's effects at
    the values they were refitted to along with it)."""
    leader_spec = Free((leader.spec,)).with_theta(leader.theta)
    return _without(model, leader.refitted).with_effects((*leader.refitted, *leader_spec))


def _rescore_jointly(series: Series, model: CraneModel, refit: tuple[EffectSpec, ...],
                     ranked: list[Scored], wins: Windows, spread: np.ndarray,
                     base_sse: np.ndarray, progress=None) -> None:
    """Score the leading candidates again with the model's fitted effects `refit` free as
    well, started from their fitted values and the candidate's fit on top of them.

    Fitted before the candidate was in the model, those effects took on what they could of
    its error, and held there they mask it: a rail tilt is a constant force, and asymmetric
    friction (fitted first, its Coulomb difference is a constant force while the trolley
    moves) had absorbed most of it, so on top of it a swing-sensor offset (a constant force
    through the load's apparent angle) fitted the rest better than the tilt, and the loop
    added the offset. Refitted together, the friction returns to its own size and the tilt
    takes its force back."""
    rest = _without(model, refit)
    start = Free(refit).values()
    reference = None
    for item in [s for s in ranked if s.reduction >= JOINT_SCREEN][:MAX_JOINT]:
        if progress:
            progress(f"refitting {', '.join(s.label for s in refit)} with {item.spec.label}")
        joint = cross_validate(series, rest, (*refit, item.spec), wins, spread, base_sse,
                               start=np.concatenate([start, item.theta]))
        if reduction(joint.held_out_sse, base_sse) <= item.reduction:
            continue
        if reference is None:
            reference = _refit_alone(series, rest, refit, wins, spread, base_sse, start)
        n = len(start)
        item.held_out_sse, item.predictions = joint.held_out_sse, joint.predictions
        item.theta, item.stderr = joint.theta[n:], joint.stderr[n:]
        item.refitted = Free(refit).with_theta(joint.theta[:n])
        _score(item, reference, window_folds(series, wins))
        _check_plausible(item, series)


def _refit_alone(series: Series, rest: CraneModel, refit: tuple[EffectSpec, ...],
                 wins: Windows, spread: np.ndarray, base_sse: np.ndarray, start: np.ndarray
                 ) -> np.ndarray:
    """Per-window held-out SSE of the model's fitted effects refitted on the folds with no
    candidate, where that beats the model as fitted (else the model's own `base_sse`): what a
    joint rescoring gains must be the candidate's, not the refit's. With the cogging term in
    the model, a friction bump of −0.01 V over ±2 cm "removed" 16 % held out and was named
    missing: refitted along with it, the term's wavelength went from 0.07974 to 0.08007 m (its
    whole fit had stopped in a dent of a flat valley); the bump itself did nothing."""
    alone = cross_validate(series, rest, refit, wins, spread, base_sse, start=start)
    return alone.held_out_sse if alone.held_out_sse.sum() < base_sse.sum() else base_sse


def _confirm(series: Series, base: CraneModel, ranked: list[Scored], wins: Windows,
             spread: np.ndarray, progress=None) -> None:
    """A second missing effect must still pay its way on top of the first: the errors of one
    missing effect leak into others (a tilt's force error also disturbs the swing a bit).

    The second is fitted afresh with the leader held at its fitted values and must remove
    MIN_REDUCTION of what is left, held-out. Fitted alone, its parameters took on part of the
    leader's error (a delay alone comes out 50 ms where it is 10 ms, to mimic missing
    Stribeck friction); refined from there together with the leader it stays in that false
    valley (a delay has no gradient below the 5 ms sub-step, and the Stribeck level it traded
    against moves only with it), and a real second effect was called explained."""
    significant = [item for item in ranked if item.significant]
    if not significant:
        return
    top = significant[0]
    others = [item for item in significant[1:] if item.spec.label not in top.lookalikes]
    for item in others[MAX_CONFIRM:]:
        item.significant = False  # far down the list: left to the next round of diagnose
        item.explained_by = top.spec.label
    if not others[:MAX_CONFIRM]:
        return
    with_top = on_top(base, top)
    top_sse, _ = base_scores(series, with_top, wins, spread)
    for item in others[:MAX_CONFIRM]:
        if progress:
            progress(f"confirming {item.spec.label} on top of {top.spec.label}")
        after = cross_validate(series, with_top, (item.spec,), wins, spread, top_sse, SCREEN)
        if reduction(after.held_out_sse, top_sse) < MIN_REDUCTION \
                or f_test_p(after.held_out_sse, top_sse, len(item.theta)) > MAX_P:
            item.significant = False
            item.explained_by = top.spec.label


def fit_in_order(series: Series, base: CraneModel, specs: tuple[EffectSpec, ...],
                 wins: Windows, spread: np.ndarray, start: np.ndarray | None = None
                 ) -> FitResult:
    """Fit `specs` together, started where adding them one after the other leads (the order
    diagnose named them): each effect fitted alone on top of those before it, held at their
    fitted values. `start` (θ of all of them, e.g. the previous model's fit and the new
    candidate's) replaces those steps.

    Fitted together from their plain starts, effects trade off against each other: the
    one-at-a-time grid raises the Stribeck level first to mimic a 10 ms delay, the delay's
    grid then finds no gain with the friction held there (its re-solve on the equation error
    is biased for a Stribeck curve, seen through smoothed rates near zero speed), and a delay
    has no gradient below the 5 ms sub-step for least squares to follow: the pair was fitted
    worse than Stribeck alone and the next diagnose found nothing left to add."""
    if start is None and len(specs) > 1:
        model, parts = base, []
        for spec in specs:
            result = _fit_on(series, model, (spec,), wins, spread)
            parts.append(result.theta)
            model = model.with_effects(result.specs)
        start = np.concatenate(parts)
    return _fit_on(series, base, tuple(specs), wins, spread, start)


def _fit_on(series: Series, model: CraneModel, specs: tuple[EffectSpec, ...], wins: Windows,
            spread: np.ndarray, start: np.ndarray | None = None) -> FitResult:
    """`specs` fitted on top of `model` on the windows it predicts worst."""
    free = Free(specs)
    sse, _ = base_scores(series, model, wins, spread)
    return fit(series, Objective(series, model, free,
                                 informative(wins, sse, 2 * MAX_FIT_WINDOWS), spread),
               start, hints=physical_starts(series, model, free))


def rank(series: Series, base: CraneModel, wins: Windows, progress=None,
         refit: tuple[EffectSpec, ...] = ()) -> tuple[list, dict]:
    """Cross-validate every candidate against the base model; ranked best first. `refit`:
    the effects of `base` fitted to this recording (at their fitted values), refitted along
    with the leading candidates (_rescore_jointly)."""
    spread = channel_spread(series, wins)
    base_sse, base_pred = base_scores(series, base, wins, spread)
    scored = []
    specs = candidates(base, series.measured_names)
    for n, spec in enumerate(specs):
        if progress:
            progress(f"candidate {n + 1}/{len(specs)}: {spec.label}")
        item = cross_validate(series, base, (spec,), wins, spread, base_sse, SCREEN)
        _score(item, base_sse, window_folds(series, wins))
        _check_plausible(item, series)
        scored.append(item)
    scored.sort(key=lambda s: -s.reduction)
    if refit:
        _rescore_jointly(series, base, tuple(refit), scored, wins, spread, base_sse, progress)
        scored.sort(key=lambda s: -s.reduction)
    _mark_lookalikes(scored)
    _settle_lookalikes(series, base, tuple(refit), scored, wins, spread, progress)
    _confirm(series, base, scored, wins, spread, progress)
    context = {"base_sse": base_sse, "base_pred": base_pred, "spread": spread}
    return scored, context


def fitted_values(item: Scored) -> dict:
    """A candidate's parameters at their fitted values, by name."""
    return dict(Free((item.spec,)).with_theta(item.theta)[0].values)


def candidate_document(item: Scored, series: Series, wins: Windows,
                       seen: evidence.Observed, fitted: dict | None = None) -> dict:
    """The docs/formats.md §3 entry of one candidate (plus its fitted values and look-alikes);
    `seen` is what the data show of the model as it stands, quoted by the evidence; `fitted`
    (label -> fitted_values) sets the separating experiments' numbers."""
    measured = series.y[wins.samples()].reshape(-1, 4)
    after = np.where(series.measured, fit_percent(measured, item.predictions.reshape(-1, 4)),
                     np.nan)
    values = fitted_values(item)
    doc = {"effect": item.spec.effect.name, "axis": item.spec.axis,
           "error_reduction": float(item.reduction),
           "fit_percent_after": channel_dict(after),
           "significant": item.significant,
           "plausible": item.implausible is None, "implausible": item.implausible,
           "t_statistic": _finite(item.t_stat),
           "p_value": _finite(item.p_value),
           "fold_reductions": [float(r) for r in item.fold_reductions],
           "params": {name: {"value": float(v), "stderr": _finite(s)}
                      for name, v, s in zip(Free((item.spec,)).names, item.theta,
                                            item.stderr)},
           "evidence": evidence.sentence(item.spec.with_values(values), series, seen),
           "held_out_error": normalised_error(item.held_out_sse.sum())}
    if item.refitted:
        doc["refit"] = {name: float(v) for name, v in zip(Free(item.refitted).names,
                                                          Free(item.refitted).values())}
    if item.explained_by:
        doc["explained_by"] = item.explained_by
    if item.lookalikes:
        doc["lookalikes"] = list(item.lookalikes)
        doc["tell_apart"] = [evidence.tell_apart(item.spec.label, other)
                             for other in item.lookalikes]
        doc["separating_experiment"] = [
            evidence.separating_request(item.spec.label, other,
                                        {item.spec.label: values, **(fitted or {})})
            for other in item.lookalikes]
    if item.compared:
        doc["whole_fit_comparison"] = [{"effect": label, "paired_t": _finite(t)}
                                       for label, t in item.compared]
    return doc


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None
