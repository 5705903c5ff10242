"""Fitting effect parameters: equation-error start, then multi-step prediction error.

The start is cheap and linear where it can be: with the measured state (smoothed rates and
accelerations) the model's accelerations are computed at θ₀ and at θ₀ + δ·e_i; where the
parameters enter linearly (friction levels, tilt, damping, drag) one least-squares solve of the
acceleration error is the exact equation-error estimate, as the paper's friction LS (23)-(25).
Parameters that enter nonlinearly (delays, time constants, clipping levels, a bump's place) get
a coarse one-at-a-time grid on the prediction error, each trial re-solving the others on the
equation error (variable projection), and physical hints where an effect has one (starts.py).
`scipy.optimize.least_squares` then refines all of them on the prediction error over the
horizon windows, with a batched finite-difference Jacobian (all perturbed models in one
parallel kernel call)."""

from __future__ import annotations

import dataclasses

import numpy as np
from numba import njit
from scipy.optimize import least_squares
from scipy.stats import qmc

from antiswing.ident.objective import Free, Objective
from antiswing.ident.predict import STANDSTILL, Windows, applied_voltage, restart_states
from antiswing.ident.sensor_terms import true_accelerations
from antiswing.ident.series import Series
from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.integrator import derivative

GRID_POINTS = 5
GAUSS_NEWTON_STEPS = 2  # on the equation error, after the grid: cheap, no simulation
MAX_EVALUATIONS = 10
# A fit uses at most this many horizon windows (the most informative, see `informative`):
# 10 s of closed-loop excitation pin down three parameters far below their bounds' width, and
# the cost of a fit then stops growing with the recording's length.
MAX_FIT_WINDOWS = 10
EDGE = 6  # samples at each end where smoothed accelerations are one-sided
# Smoothed accelerations are averages over 11 samples: every 3rd one carries nearly all the
# information at a third of the cost.
EQUATION_STRIDE = 3


@dataclasses.dataclass
class FitResult:
    theta: np.ndarray
    stderr: np.ndarray
    cost: float          # Σ_c NRMSE_c² on the fitting windows
    start_cost: float
    evaluations: int
    specs: tuple

    def params(self, free: Free) -> dict[str, dict[str, float]]:
        # a standard error the data cannot give (singular JᵀJ) is null, not infinity
        return {name: {"value": float(v), "stderr": float(s) if np.isfinite(s) else None}
                for name, v, s in zip(free.names, self.theta, self.stderr)}


@njit(cache=True)
def _accelerations(states, applied, L_ddot, p, out):
    for k in range(states.shape[0]):
        d = derivative(states[k], applied[k, 0], applied[k, 1], L_ddot[k], p)
        for c in range(4):
            out[k, c] = d[ix.XD + c]


def model_accelerations(series: Series, model: CraneModel, at: np.ndarray | None = None
                        ) -> np.ndarray:
    """(n, 4) accelerations the model gives at measured states (samples `at`, default all)
    under the measured inputs."""
    p = model.params()
    at = np.arange(len(series)) if at is None else at
    states = restart_states(series, model, p, at)
    out = np.empty((len(at), 4))
    _accelerations(states, np.ascontiguousarray(applied_voltage(series, p)[at]),
                   np.ascontiguousarray(series.L_ddot[at]), p, out)
    return out


def _equation_rows(series: Series) -> tuple[np.ndarray, np.ndarray]:
    """Samples used by the equation error (every EQUATION_STRIDE-th, no edges) and (n, 4)
    weights of their acceleration equations (drives only while moving)."""
    at = np.arange(EDGE, len(series) - EDGE, EQUATION_STRIDE)
    weights = np.ones((len(at), 4))
    weights[:, :2] = np.abs(series.yd[at, :2]) > STANDSTILL
    acc = series.ydd[at]
    spread = np.sqrt((acc ** 2 * weights).sum(axis=0) / np.maximum(weights.sum(0), 1))
    return at, weights / np.maximum(spread, 1e-9)


def equation_system(series: Series, objective: Objective, theta: np.ndarray,
                    fixed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(J, r) of the weighted acceleration error at θ: finite-difference columns per
    parameter (zero for parameter `fixed`) and the residual, for `solve_equation_step`
    (calibrate stacks the systems of several recordings)."""
    at, weights = _equation_rows(series)
    base = _shortfall(series, objective.model(theta), at)
    free = objective.free
    step = 0.1 * free.scale
    step = np.where(theta + step > free.high, -step, step)  # stay inside the bounds
    columns = []
    for i, h in enumerate(step):
        if i == fixed:
            columns.append(np.zeros(at.size * 4))
            continue
        shifted = theta.copy()
        shifted[i] += h
        columns.append(((_shortfall(series, objective.model(shifted), at) - base)
                        * weights / h).ravel())
    return np.column_stack(columns), (-base * weights).ravel()


def _shortfall(series: Series, model: CraneModel, at: np.ndarray) -> np.ndarray:
    """The model's accelerations less those the readings say (which a sensor term's
    parameters move too, through the inverted measurement path)."""
    return model_accelerations(series, model, at) - true_accelerations(series, model, at)


def solve_equation_step(free, theta: np.ndarray, J: np.ndarray, r: np.ndarray) -> np.ndarray:
    """θ after one Gauss-Newton step on the system (J, r), inside the bounds of `free`."""
    usable = np.abs(J).sum(axis=0) > 1e-9
    theta = theta.copy()
    if usable.any():
        delta, *_ = np.linalg.lstsq(J[:, usable], r, rcond=None)
        theta[usable] += delta
    return np.clip(theta, free.low, free.high)


def equation_error_step(series: Series, objective: Objective, theta: np.ndarray,
                        fixed: int | None = None) -> np.ndarray:
    """One Gauss-Newton step on the acceleration error (exact for linear parameters), leaving
    parameter `fixed` where it is."""
    J, r = equation_system(series, objective, theta, fixed)
    return solve_equation_step(objective.free, theta, J, r)


def _grid(low: float, high: float, start: float, scale: float) -> np.ndarray:
    """Coarse trial values of one parameter: magnitudes (bounded below by zero) on a geometric
    grid up to ten times their typical size, signed ones (offsets, places) ±3 typical sizes
    about the start."""
    if low >= 0.0:
        upper = min(high, 10.0 * scale)
        lower = max(low, 0.05 * scale)
        return np.unique(np.concatenate([[low], np.geomspace(lower, upper, GRID_POINTS - 1)]))
    return np.linspace(max(low, start - 3.0 * scale), min(high, start + 3.0 * scale),
                       GRID_POINTS)


def _finer(values: np.ndarray, best: float, low: float, high: float) -> np.ndarray:
    """Second look between the best coarse value and its neighbours."""
    at = int(np.argmin(np.abs(values - best)))
    left = values[at - 1] if at > 0 else best
    right = values[at + 1] if at + 1 < len(values) else best
    return np.clip(np.array([(left + best) / 2, (3 * best + left) / 4, (3 * best + right) / 4,
                             (right + best) / 2]), low, high)


def _best_of(series: Series, objective: Objective, theta: np.ndarray, i: int,
             values: np.ndarray) -> np.ndarray:
    """Best of θ with θ_i set to each value and the other parameters re-solved on the
    equation error for it (variable projection: a bump's height follows its trial place)."""
    trials = np.repeat(theta[None], len(values) + 1, axis=0)
    trials[1:, i] = values
    if len(theta) > 1:
        trials[1:] = [equation_error_step(series, objective, trial, fixed=i)
                      for trial in trials[1:]]
    return trials[int(np.argmin(objective.window_sse(trials).sum(axis=1)))]


def coarse_search(series: Series, objective: Objective, theta: np.ndarray) -> np.ndarray:
    """One-at-a-time grid on the prediction error, then a finer look around the best value
    (one batched evaluation each)."""
    free = objective.free
    theta = theta.copy()
    for i in range(len(theta)):
        values = _grid(free.low[i], free.high[i], free.values()[i], free.scale[i])
        theta = _best_of(series, objective, theta, i, values)
        theta = _best_of(series, objective, theta, i, _finer(values, theta[i], free.low[i],
                                                             free.high[i]))
    return theta


# Finite-difference steps, in parameter scales. An effect's prediction error is rough on a
# fine scale (friction that sticks or slips, a delay on the sub-step lattice), so its step is
# coarse; a user term is a smooth formula, and a coarse step is wrong for it where it is most
# sensitive: 2 % of a cogging wavelength of 8 cm turns its sine's phase by a radian 60 cm
# along the jib, and least squares stopped where it started (the fitted wavelength followed
# its start, 0.3 % off the truth, with an error bar a tenth of that).
STEP = 0.02
SMOOTH_STEP = 0.001


def _jacobian_steps(objective: Objective, theta: np.ndarray) -> np.ndarray:
    free = objective.free
    # calibrate's parameters (base_params.BaseFree) are the crane file's, none a user term
    smooth = np.array([getattr(spec.effect, "smooth", False)
                       for spec in getattr(free, "specs", ()) for _ in spec.effect.params],
                      dtype=bool)
    step = (np.where(smooth, SMOOTH_STEP, STEP) if smooth.size else STEP) * free.scale
    # step inward from an upper bound; delays resolve only to the 5 ms sub-step
    return np.where(theta + step > free.high, -step, step)


def _batch_jacobian(objective: Objective, x: np.ndarray, moved: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(residuals at x, finite-difference Jacobian of the parameters `moved`), one batched
    evaluation of all the perturbed models."""
    steps = _jacobian_steps(objective, x)[moved]
    shifted = np.repeat(x[None], len(steps), axis=0)
    shifted[np.arange(len(steps)), np.flatnonzero(moved)] += steps
    r = objective.residuals(np.vstack([x, shifted])).reshape(len(steps) + 1, -1)
    return r[0], ((r[1:] - r[0]) / steps[:, None]).T


def refine(objective: Objective, theta: np.ndarray, max_evaluations: int = MAX_EVALUATIONS
           ) -> tuple[np.ndarray, np.ndarray]:
    """least_squares on the prediction error; returns θ and its Jacobian at the solution.

    A parameter the Jacobian cannot see at the start (a delay on the 5 ms sub-step lattice: a
    small step changes nothing) is held there while the others move (polish scans it after):
    left free, its zero column stalled the trust region, and a Stribeck curve that had taken
    on part of a delay stayed 10 % high beside the right delay, at ten times the cost."""
    free = objective.free
    all_params = np.ones(len(theta), dtype=bool)
    lo, hi = free.low, free.high
    x0 = np.clip(theta, lo + 1e-12 * (hi - lo), hi - 1e-12 * (hi - lo))
    r0, J0 = _batch_jacobian(objective, x0, all_params)
    moved = np.abs(J0).sum(axis=0) > 0.0
    if not moved.any():
        return x0, J0
    cache: dict = {"x": x0[moved], "r": r0, "J": J0[:, moved]}

    def full(x_moved):
        x = x0.copy()
        x[moved] = x_moved
        return x

    def batch(x_moved):
        if "x" not in cache or not np.array_equal(cache["x"], x_moved):
            cache["x"] = x_moved.copy()
            cache["r"], cache["J"] = _batch_jacobian(objective, full(x_moved), moved)
        return cache

    result = least_squares(lambda x: batch(x)["r"], x0[moved], jac=lambda x: batch(x)["J"],
                           bounds=(lo[moved], hi[moved]), x_scale=free.scale[moved],
                           max_nfev=max_evaluations, method="trf")
    theta = full(result.x)
    if moved.all():
        return theta, batch(result.x)["J"]
    return theta, _batch_jacobian(objective, theta, all_params)[1]


def standard_errors(objective: Objective, J: np.ndarray, cost: float,
                    residual: np.ndarray | None = None) -> np.ndarray:
    """Parameter standard errors: the larger of two estimates of the Gauss-Newton covariance.

    - s²(JᵀJ)⁻¹ with s² counted over independent pieces of evidence, one per window and
      channel, since residuals inside a window are strongly correlated (they grow from the
      restart);
    - with the `residual` at the solution, the cluster-robust sandwich (JᵀJ)⁻¹ (Σ_w g_w g_wᵀ)
      (JᵀJ)⁻¹ over the windows (g_w = J_wᵀ r_w, window w's score; the small-sample factor
      W/(W − n)): it takes the correlation inside each window as the data show it and allows
      windows of different spread (the fitting windows are those the model predicted worst).
      The first alone made a cogging wavelength's error bar half of this one, and the fitted
      wavelength 4-14 of those error bars from the truth over three noise seeds.

    The sandwich rests on few windows (20 or so) and is uncertain by a sixth itself; taking
    the larger of the two never reports less uncertainty than either gives."""
    n = J.shape[1]
    windows = objective.measured.shape[0]
    s2 = cost / max(windows * 4 - n, 1)
    try:
        bread = np.linalg.pinv(J.T @ J)
    except np.linalg.LinAlgError:
        return np.full(n, np.inf)
    plain = np.sqrt(np.clip(np.diag(bread) * s2, 0.0, None))
    if residual is None or windows <= n:
        return plain
    scores = np.einsum("wkn,wk->wn", J.reshape(windows, -1, n), residual.reshape(windows, -1))
    robust = bread @ (scores.T @ scores) @ bread * windows / (windows - n)
    return np.maximum(plain, np.sqrt(np.clip(np.diag(robust), 0.0, None)))


# A magnitude the Jacobian cannot see is also scanned on this many points from its lower bound
# to twice its size (a 10 ms delay of typical size 30 ms: every 5 ms sub-step from 0 to 60 ms)
LATTICE_POINTS = 13


def _scan_values(free, theta: np.ndarray, i: int) -> tuple[np.ndarray, float]:
    """Trial values of parameter i, and the fine scan's step: ±30 % about it and, for a
    magnitude, LATTICE_POINTS from its lower bound to twice its size."""
    half = 0.3 * max(abs(theta[i]), free.scale[i])
    offsets = np.linspace(-half, half, GRID_POINTS + 1)
    values = theta[i] + offsets
    if free.low[i] >= 0.0:
        top = min(free.high[i], 2.0 * max(abs(theta[i]), free.scale[i]))
        values = np.concatenate([values, np.linspace(free.low[i], top, LATTICE_POINTS)])
    return np.clip(values, free.low[i], free.high[i]), float(offsets[1] - offsets[0])


def polish(objective: Objective, theta: np.ndarray, J: np.ndarray,
           scan: Objective | None = None) -> tuple[np.ndarray, dict[int, float]]:
    """Scan the parameters the Jacobian cannot see (a delay on the 5 ms sub-step lattice, a
    breakaway level inside a stick-slip switch): there least_squares stops dead. Returns θ
    and, for each scanned parameter, the fine scan's step (its resolution).

    The trials are judged on `scan` when given: the same model on more windows, spread over
    the data. A fit's own windows are the few the model predicted worst, and a delay's
    minimum is one sub-step wide: on the 10 worst of 120 windows of a 240 s recording with
    Stribeck friction and the 10 ms delay, 20-25 ms fitted best (it covers the friction's
    error where that error is largest) and lost held out, while on all of them 10 ms was
    clearly best. Near its start alone (±30 %) the scan never got back to it."""
    judge = scan if scan is not None else objective
    steps = {}
    for i in np.flatnonzero(np.abs(J).sum(axis=0) == 0.0):
        values, step = _scan_values(objective.free, theta, i)
        trials = np.repeat(theta[None], len(values) + 1, axis=0)
        trials[1:, i] = values
        theta = trials[int(np.argmin(judge.window_sse(trials).sum(axis=1)))]
        steps[int(i)] = step
    return theta, steps


def informative(wins: Windows, base_sse: np.ndarray, count: int = MAX_FIT_WINDOWS) -> Windows:
    """At most `count` of the windows: those the model as it stands predicts worst
    (`base_sse` per window), where the evidence about a missing effect is (a jib that sticks
    at a few reversals shows in a few windows only)."""
    if len(wins.starts) <= count:
        return wins
    pick = np.sort(np.argsort(base_sse)[::-1][:count])
    return Windows(wins.starts[pick], wins.length)


def spread_out(wins: Windows, count: int) -> Windows:
    """At most `count` of the windows, evenly spread over them."""
    if len(wins.starts) <= count:
        return wins
    pick = np.unique(np.linspace(0, len(wins.starts) - 1, count).round().astype(int))
    return Windows(wins.starts[pick], wins.length)


# Starts sampled about a fit's own (best_starts): a quasi-random cloud this many points strong
# (16 left the delay of the 30 s case in tests/ident/test_wb_lookalike_fits.py on its ledge),
# each parameter within this fraction of its size either way
CLOUD_POINTS = 32
CLOUD_RADIUS = 0.1


def best_starts(objective: Objective, starts: list[np.ndarray], keep: int = 3) -> list[np.ndarray]:
    """The `keep` best of `starts` and of a cloud of CLOUD_POINTS about the first (a Sobol
    sequence, each parameter within CLOUD_RADIUS of its size, max(|value|, typical)), by their
    cost, all judged in one batched evaluation; best first.

    Where friction sticks or slips the prediction error is piecewise smooth: a slightly
    higher Stribeck level or speed makes the trolley stick at a reversal it slid through, and
    the error jumps. Least squares stops at the first such wall (the delay and a motor lag,
    each fitted with Stribeck friction on a 60 s recording, ended 1.8× and 1.4× above the
    valley floor that a start 5-10 % away reaches), and which of two look-alikes a
    comparison prefers then depends on which fit was luckier."""
    free = objective.free
    centre = starts[0]
    size = np.maximum(np.abs(centre), free.scale)
    unit = qmc.Sobol(len(centre), seed=0).random(CLOUD_POINTS) * 2.0 - 1.0
    cloud = np.clip(centre + CLOUD_RADIUS * size * unit, free.low, free.high)
    trials = np.vstack([*starts, cloud])
    order = np.argsort(objective.window_sse(trials).sum(axis=1), kind="stable")
    return [trials[k] for k in order[:keep]]


def _refined(objective: Objective, start: np.ndarray, scan: Objective | None = None
             ) -> tuple[np.ndarray, np.ndarray, float, dict]:
    theta, J = refine(objective, start)
    theta, scanned = polish(objective, theta, J, scan)
    return theta, J, float(objective.window_sse(theta[None]).sum()), scanned


def fit(series: Series, objective: Objective, start: np.ndarray | None = None,
        screen: float = 0.0, hints: list[np.ndarray] = (), scan: Objective | None = None
        ) -> FitResult:
    """Fit the free parameters of `objective` on its windows.

    Without `start` the parameters begin at their starting values and get the coarse grid;
    with it (a fit of similar data) only the equation-error steps. `hints` are further
    starting vectors (physical guesses, see starts.py). With `screen` > 0 a fit whose starts
    remove less than that fraction of the squared error stops there: a candidate that cannot
    do better than that in-sample cannot be significant held-out. `scan`: the objective on
    wider windows that judges the scan of parameters the Jacobian cannot see (polish)."""
    free = objective.free
    if not free.names:  # only fixed terms (a user term without parameters): nothing to fit
        cost = float(objective.window_sse(np.zeros((1, 0))).sum())
        return FitResult(np.zeros(0), np.zeros(0), cost, cost, objective.evaluations,
                         free.specs)
    reference = free.values()  # the effects at their starting values: usually switched off
    theta0 = reference if start is None else np.asarray(start, dtype=float)
    linear = equation_error_step(series, objective, theta0)
    candidates = [reference, theta0, linear, *hints]
    costs = objective.window_sse(np.stack(candidates)).sum(axis=1)
    start_cost = float(costs[0])
    if start is None:
        candidates.append(coarse_search(series, objective, candidates[int(np.argmin(costs))]))
        costs = np.append(costs, objective.window_sse(candidates[-1][None]).sum())
    best = int(np.argmin(costs))
    if screen > 0 and costs[best] > (1.0 - screen) * start_cost:
        return FitResult(candidates[best], np.full(len(theta0), np.inf), float(costs[best]),
                         start_cost, objective.evaluations, free.with_theta(candidates[best]))
    polished = candidates[best]
    for _ in range(GAUSS_NEWTON_STEPS):
        polished = equation_error_step(series, objective, polished)
    candidates.append(polished)
    costs = np.append(costs, objective.window_sse(polished[None]).sum())
    # a hint is refined on its own too: its place is right even when its first cost is not
    theta, J, cost, scanned = min((_refined(objective, start, scan) for start in
                                   [candidates[int(np.argmin(costs))], *hints]),
                                  key=lambda result: result[2])
    stderr = standard_errors(objective, J, cost, objective.residuals(theta[None])[0])
    for i, step in scanned.items():
        stderr[i] = step / np.sqrt(12.0)  # known only to the scan's resolution
    return FitResult(theta, stderr, cost, start_cost, objective.evaluations,
                     free.with_theta(theta))
