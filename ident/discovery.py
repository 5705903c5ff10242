"""Discovery: the form of a missing term, by sparse regression of the equation residual.

The residual of the equation that carries the unexplained part (unexplained.analyse) is
expressed in the units of a user term on that channel (ident/terms.py: a force over the
trolley mass, a torque over J₀ or over m L²) and regressed on a library of physically
meaningful candidates, each a formula in the crane's variables:

- polynomials of the states: positions, rates, accelerations, squares, the products of each
  position with its own rate (a constant too: a steady force),
- friction-like shapes: sign(rate) and |rate|·rate (Coulomb-like and quadratic drag),
- the commands u_x, u_γ (a force that follows the drive),
- sin/cos of the positions x and γ at the wavelength of the residual's spectrum against that
  position (cogging, a wavy rail), and of time at the residual's temporal spectral peak (a gust),
- accelerations of the other coordinates: a swing reading off by a factor leaves a swing-
  equation force that follows the trolley's acceleration (the sensor-scale case).

The regression is orthogonal matching pursuit (scikit-learn's `orthogonal_mp`, its whole path
in one call): greedy, exact least squares on each support, no penalty to tune. The number of
terms is chosen on held-out windows: the horizon windows are split into interleaved folds
(diagnose.fold_of) and a term is kept only when it lowers the held-out error by at least
MIN_GAIN. A periodic pair becomes a*sin(2*pi*q/w + p), whose wavelength w is then fitted too
(scipy least_squares, from the spectral peak). The proposal is a `term:` string that --model
accepts as it is; its error reduction is measured on held-out windows like an effect's.

Two other forms compete with the formula, held out: a φ formula is also tried as a force on
the load (`term:load:`, which pulls the trolley too: a gust), and when the residual is a
reading's scale error (unexplained.sensor_scales) that reading is tried as a sensor term
(`sensor:CHANNEL:(1 + k)*CHANNEL`, ident/sensor_terms.py). The one removing most is proposed.
"""

from __future__ import annotations

import math

import numpy as np
import sympy
from scipy.optimize import least_squares
from sklearn.linear_model import orthogonal_mp

from antiswing.ident import diagnose as dg
from antiswing.ident import residuals, sensor_terms, terms
from antiswing.ident import unexplained as ux
from antiswing.ident.objective import channel_spread
from antiswing.ident.predict import STANDSTILL, Windows
from antiswing.ident.series import CHANNELS, Series
from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel

MAX_TERMS = 4
# a further library term must lower the held-out residual variance by this much of the
# residual's variance (a noise column gains nothing held out; 1 % keeps the second term of a
# spring -k (x - x0), which x² alone mimics over a short travel to 98.7 %)
MIN_GAIN = 0.01
FOLDS = 4
# every 3rd sample: the residual is low-passed over 9, so the others repeat what it says
STRIDE = 3
TIME_PAD = 8


def term_residual(series: Series, model: CraneModel, channel: int) -> np.ndarray:
    """(N,) the low-passed force the `channel` equation lacks, in that channel's term units."""
    p = model.params()
    forces = residuals.generalised_forces(series, model, True)[:, channel]
    if channel == 0:
        scale = p[ix.M_TROLLEY]
    elif channel == 1:
        scale = p[ix.J0]
    else:
        scale = p[ix.M_LOAD] * series.L ** 2
    return ux.lowpass((forces / scale)[:, None])[:, 0]


def _temporal_period(t: np.ndarray, r: np.ndarray) -> float:
    """Period [s] of the residual's strongest component in time (zero-padded spectrum)."""
    centred = r - r.mean()
    n = TIME_PAD * len(r)
    power = np.abs(np.fft.rfft(centred, n)) ** 2
    freq = np.fft.rfftfreq(n, float(np.median(np.diff(t))))
    power[freq < 2.0 / (t[-1] - t[0])] = 0.0  # two cycles at least over the record
    return float(1.0 / freq[int(np.argmax(power))])


def library(series: Series, channel: int, r: np.ndarray, keep: np.ndarray
            ) -> tuple[list[str], np.ndarray, dict]:
    """(formulas, (n, K) columns at the kept samples, periodic pairs found) of the candidates."""
    values = {name: ux.lowpass(v[:, None])[:, 0] for name, v in ux.variables(series).items()}
    cols: dict[str, np.ndarray] = {"1": np.ones(len(series))}
    # an unmeasured channel (a planar crane's slew and θ) or a command that never moved has no
    # variables (unexplained.variables): no candidate term is built on it
    measured = [c for c in CHANNELS if c in values]
    for c in measured:
        q, rate = values[c], values[f"{c}_dot"]
        cols[c], cols[f"{c}_dot"] = q, rate
        if c != CHANNELS[channel] or c in ("phi", "theta"):
            cols[f"{c}_ddot"] = values[f"{c}_ddot"]
        cols[f"{c}**2"], cols[f"{c}*{c}_dot"] = q ** 2, q * rate
        cols[f"abs({c}_dot)*{c}_dot"] = np.abs(rate) * rate
    drives = [c for c in ("x", "gamma") if c in values]
    for c in drives:
        cols[f"sign({c}_dot)"] = np.tanh(values[f"{c}_dot"] / STANDSTILL)
    if channel >= 2 and {"x", "gamma"} <= set(values):  # the slew's forcing of the swing scales with the radius x
        cols["x*gamma_ddot"] = values["x"] * values["gamma_ddot"]
        cols["x*gamma_dot**2"] = values["x"] * values["gamma_dot"] ** 2
    cols.update({u: values[u] for u in ("u_x", "u_gamma") if u in values})
    periodic = {}
    for c in drives:
        q = values[c]
        wavelength, _, _ = ux.spatial_period(q[keep], r[keep])
        if wavelength < np.ptp(q[keep]) / 2:
            periodic[c] = wavelength
            cols[f"sin(2*pi*{c}/{wavelength:.6g})"] = np.sin(2 * np.pi * q / wavelength)
            cols[f"cos(2*pi*{c}/{wavelength:.6g})"] = np.cos(2 * np.pi * q / wavelength)
    period = _temporal_period(series.t[keep], r[keep])
    periodic["t"] = period
    cols[f"sin(2*pi*t/{period:.6g})"] = np.sin(2 * np.pi * series.t / period)
    cols[f"cos(2*pi*t/{period:.6g})"] = np.cos(2 * np.pi * series.t / period)
    names = list(cols)
    return names, np.column_stack([cols[n][keep] for n in names]), periodic


def _heldout_path(X: np.ndarray, y: np.ndarray, folds: np.ndarray) -> np.ndarray:
    """(MAX_TERMS + 1,) held-out residual variance with 0..MAX_TERMS library terms."""
    out = np.zeros(MAX_TERMS + 1)
    for k in range(FOLDS):
        train, test = folds != k, folds == k
        path = orthogonal_mp(X[train], y[train], n_nonzero_coefs=MAX_TERMS, return_path=True)
        out[0] += np.sum(y[test] ** 2)
        for j in range(MAX_TERMS):
            coef = path[:, j] if path.ndim == 2 else path
            out[j + 1] += np.sum((y[test] - X[test] @ coef) ** 2)
    return out / np.sum(y ** 2)


def select(X: np.ndarray, y: np.ndarray, folds: np.ndarray) -> np.ndarray:
    """Coefficients (K,) of the sparse fit: as many terms as pay their way held out.

    The support is chosen on centred columns (a constant column, if any, kept as it is): over
    a short travel x, x² and a constant are nearly the same column, and centring lets the
    mean go to the constant and the variation to the column that shapes it (a spring
    −k (x − x0) is then k·x + c, not x² alone). The coefficients are refitted uncentred."""
    constant = np.ptp(X, axis=0) == 0
    centred = np.where(constant, X, X - X.mean(axis=0))
    norms = np.maximum(np.sqrt((centred ** 2).mean(axis=0)), 1e-300)
    Xn = centred / norms
    heldout = _heldout_path(Xn, y, folds)
    count = 1
    while count < MAX_TERMS and heldout[count + 1] < heldout[count] - MIN_GAIN * heldout[0]:
        count += 1
    support = np.flatnonzero(orthogonal_mp(Xn, y, n_nonzero_coefs=count))
    coef = np.zeros(X.shape[1])
    coef[support] = np.linalg.lstsq(X[:, support], y, rcond=None)[0]
    return coef


def _sample_folds(series: Series, wins: Windows, keep: np.ndarray) -> np.ndarray:
    """Fold of each kept sample: that of its horizon window, windows interleaved (fold_of)."""
    fold_of_window = np.floor(np.arange(len(wins.starts)) * (np.sqrt(5.0) - 1.0) * 2
                              ).astype(int) % FOLDS
    which = np.clip(np.searchsorted(wins.starts, np.arange(len(series)), side="right") - 1,
                    0, len(wins.starts) - 1)
    return fold_of_window[which][keep]


def _formula(names, coef, periodic, values, keep, r) -> tuple[str, dict, set]:
    """The selected terms as one formula with named coefficients, periodic pairs merged into
    amplitude·sin(2π q/w + phase) with w refitted; returns (formula, {name: value}, the names
    of the wavelengths and periods)."""
    chosen = {n: c for n, c in zip(names, coef) if c != 0.0}
    parts, starts, linear = [], {}, []
    for var, wavelength in periodic.items():
        s_name = f"sin(2*pi*{var}/{wavelength:.6g})"
        c_name = f"cos(2*pi*{var}/{wavelength:.6g})"
        if s_name in chosen or c_name in chosen:
            a_s, a_c = chosen.pop(s_name, 0.0), chosen.pop(c_name, 0.0)
            suffix = "" if not parts else str(len(parts) + 1)
            a, w, ph = f"a{suffix}", ("w" if var != "t" else "T") + suffix, f"p{suffix}"
            parts.append((var, a, w, ph))
            starts[a], starts[w], starts[ph] = math.hypot(a_s, a_c), wavelength, \
                math.atan2(a_c, a_s)
    for i, name in enumerate(chosen):
        coefficient = f"k{i + 1}"
        starts[coefficient] = chosen[name]
        linear.append((name, coefficient))
    text = " + ".join([f"{a}*sin(2*pi*{var}/{w} + {ph})" for var, a, w, ph in parts]
                      + [f"{k}*{name}" if name != "1" else k for name, k in linear])
    return text, _refit(text, starts, values, keep, r, parts), {w for _, _, w, _ in parts}


def _refit(text: str, starts: dict, values: dict, keep: np.ndarray, r: np.ndarray,
           parts: list) -> dict:
    """All coefficients, wavelengths and phases of the formula fitted to the residual (the
    wavelength enters nonlinearly; it starts from the spectral peak)."""
    expr = terms.parse_term(f"{terms.PREFIX}x:{text}").effect.expr

    symbols = sorted(expr.free_symbols, key=lambda s: s.name)
    params = [s for s in symbols if s.name in starts]
    variables = [s for s in symbols if s.name not in starts]
    fn = sympy.lambdify(params + variables, expr, "numpy")
    data = [values[s.name][keep] for s in variables]
    x0 = np.array([starts[s.name] for s in params])

    def residual(theta):
        return np.broadcast_to(fn(*theta, *data), r[keep].shape) - r[keep]

    lo = np.full(len(x0), -np.inf)
    hi = np.full(len(x0), np.inf)
    for var, _, w, _ in parts:
        i = [s.name for s in params].index(w)
        lo[i], hi[i] = 0.8 * x0[i], 1.25 * x0[i]
    fitted = least_squares(residual, x0, bounds=(lo, hi), x_scale=np.maximum(np.abs(x0), 1e-6),
                           max_nfev=100 * (len(x0) + 1))
    return dict(zip([s.name for s in params], map(float, fitted.x)))


def term_string(channel: str, text: str, fitted: dict, wavelengths: set) -> str:
    """The `term:` string with every parameter's start (and a wavelength's bounds)."""
    settings = []
    for name, value in fitted.items():
        if name in wavelengths:
            settings.append(f"{name}={value:.6g}[{0.5 * value:.6g},{2.0 * value:.6g}]")
        else:
            settings.append(f"{name}={value:.6g}")
    return f"{terms.PREFIX}{channel}:{text}; " + "; ".join(settings)


def propose(series: Series, model: CraneModel, wins: Windows, channel: int) -> dict | None:
    """The `proposal` of `unexplained`: {"term", "error_reduction", ...} or None when the
    library has nothing that pays its way held out."""
    r = term_residual(series, model, channel)
    keep = np.zeros(len(series), dtype=bool)
    margin = residuals.EDGE_SAMPLES + ux.LOWPASS
    keep[margin:len(series) - margin] = True
    if channel < 2:  # a drive's equation says something only while it moves
        keep &= np.abs(series.yd[:, channel]) > STANDSTILL
    keep[np.arange(len(series)) % STRIDE != 0] = False
    if keep.sum() < 10 * FOLDS:
        return None
    names, X, periodic = library(series, channel, r, keep)
    folds = _sample_folds(series, wins, keep)
    coef = select(X, r[keep], folds)
    if not np.any(coef):
        return None
    values = {name: ux.lowpass(v[:, None])[:, 0] for name, v in ux.variables(series).items()}
    text, fitted, wavelengths = _formula(names, coef, periodic, values, keep, r)
    proposal = term_string(CHANNELS[channel], text, fitted, wavelengths)
    found = _held_out(series, model, wins, proposal, terms.parse_term(proposal))
    if CHANNELS[channel] == "phi":  # a swing force may be a force on the load: held out decides
        load = _as_load_force(series, text, fitted, wavelengths)
        on_load = _held_out(series, model, wins, load, terms.parse_term(load))
        if on_load["error_reduction"] > found["error_reduction"]:
            found = on_load
    return {**found, "residual_explained": float(1.0 - np.sum((r[keep] - X @ coef) ** 2)
                                                 / max(np.sum(r[keep] ** 2), 1e-300))}


def _as_load_force(series: Series, text: str, fitted: dict, wavelengths: set) -> str:
    """The φ-equation formula as a horizontal force on the load (`term:load:`): a force f per
    unit load mass gives the swing −f cos φ cos θ / L (and pulls the trolley, which a φ term
    leaves out), so its linear coefficients start at −L times the φ term's (small swings)."""
    L = float(np.median(series.L))
    scaled = {name: (-L * value if name[0] in "ak" else value) for name, value in fitted.items()}
    return term_string("load", text, scaled, wavelengths)


def propose_sensor(series: Series, model: CraneModel, wins: Windows, channel: str,
                   gain: float) -> dict:
    """The `proposal` when the evidence points at a reading, not a force (unexplained.
    sensor_scales: rescaling the `channel` reading by 1 − gain removes most of the residual):
    a sensor term, that reading (1 + k) times the truth, k starting at the scale test's gain."""
    proposal = sensor_terms.scale_term(channel, gain)
    return _held_out(series, model, wins, proposal, sensor_terms.parse_sensor(proposal))


def _held_out(series: Series, model: CraneModel, wins: Windows, proposal: str, spec
              ) -> dict:
    """{"term": the proposal, "error_reduction": its spec's, held out as an effect's}."""
    start = np.array([spec.values[p.name] for p in spec.effect.params])
    spread = channel_spread(series, wins)
    base_sse, _ = dg.base_scores(series, model, wins, spread)
    scored = dg.cross_validate(series, model, (spec,), wins, spread, base_sse, start=start)
    return {"term": proposal, "error_reduction": dg.reduction(scored.held_out_sse, base_sse)}
