"""What the model leaves unexplained: which equation carries it, what it follows, its signature.

Works on the generalised force each equation of motion lacks at the measured states
(residuals.generalised_forces, the model's accelerations smoothed like the measured ones),
low-passed over LOWPASS samples so that differentiation noise does not drown the shape.

- Channel: per equation, the residual's RMS over that of the model's own twin (each window's
  prediction re-measured by the encoders: what a perfect model leaves through noise, smoothing
  and restarts); the largest ratio carries it. A generalised force keeps a trolley force in the
  x equation, where a swing acceleration would show it in φ too (the swing follows ẍ).
- Depends on: the share of the residual's variance explained by its mean curve over DEP_BINS
  equal-count bins of each variable (the correlation ratio η²). Chosen over mutual information
  because it needs no density estimate, reads directly as "fraction of the force this variable
  accounts for", and catches non-monotone relations (a force that repeats along the travel has
  almost no correlation with x but η² ≈ 0.8-0.9); the bias of η² on pure noise, about
  DEP_BINS/N (1 % on a 30 s record), is subtracted.
- Sensor side: a reading off by a factor leaves a force that follows what the equation couples
  to (φ 10 % high: a φ-equation force following ẍ); each reading is rescaled and the residual
  regressed on the change (sensor_scales): a good fit puts that reading first.
- Signature: periodicity along the travel (the residual resampled onto a uniform grid of the
  channel's position, the spectrum's peak wavelength), dependence on the direction of motion
  (mean residual moving + vs −), conservative or dissipative (η² on position vs on rate),
  whether it follows the command.
"""

from __future__ import annotations

import numpy as np

from antiswing.ident import residuals
from antiswing.ident.predict import STANDSTILL, Windows
from antiswing.ident.series import CHANNELS, Series
from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel

# Above this multiple of the noise floor the model does not predict to the noise. On 12 seeds
# of the plain lab run (nothing hidden) E/floor lies in 0.78-1.60 (mean 1.16, sd 0.22):
# 2 is 3.8 sd above the mean and 25 % above the worst seed (docs/workbench.md).
FLOOR_MULTIPLE = 2.0
LOWPASS = 9           # samples (90 ms at 100 Hz): shorter than any drive or swing period
DEP_BINS = 32
EDGE = residuals.EDGE_SAMPLES
MIN_SHARE = 0.05      # η² above the noise bias below which a variable is not listed
GRID = 256            # points of the position grid the spectrum is taken on
PAD = 16              # zero-padding of the position spectrum
SCALE_STEP = 0.01     # relative rescaling of a reading for the sensor-scale test
# A reading's rescaling explains the residual when it accounts for half its variance and more
# than any variable does (a swing reading 10 % high: R² 0.81-0.84; nothing hidden: below 0.06)
SENSOR_R2 = 0.5
PERIODIC_SHARE = 0.3  # share of the position spectrum in one peak (cogging 8 cm: 0.87)
# An equation stands out when its residual is this many times the model twin's (nothing
# hidden: 0.79-1.42 on 8 seeds, θ highest; cogging: x 3.0; φ 10 % high: φ 2.1-2.4)
MIN_EXCESS = 1.5
DIRECTION_SHARE = 0.25  # direction-dependent: means moving ± differ by this many residual sd
_POSITION_UNIT = {"x": "m", "gamma": "rad", "phi": "rad", "theta": "rad"}
_PART = {"x": "a trolley force", "gamma": "a jib torque",
         "phi": "an in-plane swing (φ) acceleration", "theta": "an out-of-plane swing (θ) "
                                                          "acceleration"}


def predicts_to_floor(error: float, floor: float, white: bool) -> bool:
    """The model predicts to the sensor-noise floor: within FLOOR_MULTIPLE and white errors."""
    return bool(white and error <= FLOOR_MULTIPLE * floor)


def lowpass(r: np.ndarray) -> np.ndarray:
    kernel = np.ones(LOWPASS) / LOWPASS
    return np.apply_along_axis(lambda col: np.convolve(col, kernel, "same"), 0, r)


def variables_names() -> list[str]:
    """Every name `depends_on` may use."""
    return (["t"] + [f"{c}{d}" for c in CHANNELS for d in ("", "_dot", "_ddot")]
            + ["u_x", "u_gamma"])


def variables(series: Series) -> dict[str, np.ndarray]:
    """The variables a residual may follow, by the names `depends_on` uses."""
    out = {"t": series.t}
    for i, c in enumerate(CHANNELS):
        if series.measured[i]:  # a constant placeholder would only echo time (its bins)
            out[c], out[f"{c}_dot"], out[f"{c}_ddot"] = series.y[:, i], series.yd[:, i], \
                series.ydd[:, i]
    for j, u in enumerate(("u_x", "u_gamma")):
        if np.ptp(series.u[:, j]) > 0:
            out[u] = series.u[:, j]
    return out


def explained_share(x: np.ndarray, y: np.ndarray, bins: int = DEP_BINS) -> float:
    """η²: the share of var(y) explained by y's mean in equal-count bins of x, less the share
    noise alone gets (bins − 1)/(N − 1)."""
    order = np.argsort(x, kind="stable")
    groups = np.array_split(y[order], bins)
    total = float(np.sum((y - y.mean()) ** 2))
    if total <= 0:
        return 0.0
    between = sum(len(g) * (g.mean() - y.mean()) ** 2 for g in groups if len(g))
    return float(between / total - (bins - 1) / (len(y) - 1))


def model_twin(series: Series, pred: np.ndarray, wins: Windows, seed: int = 0
               ) -> tuple[Series, np.ndarray]:
    """The recording as the model itself would have made it: each window's prediction (W, H, 4)
    in place of the measurement, re-measured by the encoders; and the mask of samples whose
    residual means something (inside a window, away from the restart jumps)."""
    y = series.y.copy()
    idx = wins.samples()
    y[idx] = pred
    y[wins.starts] = series.y[wins.starts]
    twin = residuals.noise_twins(residuals.with_channels(series, y), seed)[1]
    keep = np.zeros(len(series), dtype=bool)
    # the smoothing and the low-pass both reach across a jump; a short horizon's windows
    # (0.25 s: 26 samples) would keep nothing, so at most a quarter of each end goes (the twin
    # restarts at the same samples, so what is left of the jumps is in both)
    margin = min(EDGE + LOWPASS, idx.shape[1] // 4)
    keep[idx[:, margin:idx.shape[1] - margin]] = True
    return twin, keep


def channel_excess(series: Series, model: CraneModel, wins: Windows, pred: np.ndarray,
                   seed: int = 0) -> np.ndarray:
    """(4,) RMS of the low-passed equation residual over that of the model's own twin (what a
    perfect model leaves there: sensor noise, smoothing, the restarts)."""
    twin, keep = model_twin(series, pred, wins, seed)
    real = lowpass(residuals.generalised_forces(series, model, True))[keep]
    own = lowpass(residuals.generalised_forces(twin, model, True))[keep]
    return np.sqrt((real ** 2).mean(axis=0)) / np.maximum(np.sqrt((own ** 2).mean(axis=0)),
                                                          1e-300)


def depends_on(r: np.ndarray, values: dict[str, np.ndarray]) -> list[tuple[str, float]]:
    """(name, η²) of the variables residual r follows, strongest first."""
    shares = [(name, explained_share(v, r)) for name, v in values.items()]
    shares.sort(key=lambda item: -item[1])
    return [(name, share) for name, share in shares if share >= MIN_SHARE]


def spatial_period(position: np.ndarray, r: np.ndarray) -> tuple[float, float, float]:
    """(wavelength, share of the power in that spectral peak, its amplitude) of r resampled
    onto a uniform grid of `position` (mean per cell): a force tied to places along the
    travel."""
    edges = np.linspace(position.min(), position.max(), GRID + 1)
    cell = np.clip(np.searchsorted(edges, position, side="right") - 1, 0, GRID - 1)
    counts = np.bincount(cell, minlength=GRID)
    sums = np.bincount(cell, weights=r, minlength=GRID)
    seen = counts > 0
    grid = np.interp(np.arange(GRID), np.flatnonzero(seen), sums[seen] / counts[seen])
    grid -= grid.mean()
    power = np.abs(np.fft.rfft(grid)) ** 2
    power[:2] = 0.0  # the mean and one cycle over the whole travel are no period
    peak = int(np.argmax(power))
    share = float(power[max(peak - 1, 0):peak + 2].sum() / max(power.sum(), 1e-300))
    # the wavelength from a zero-padded spectrum: the plain one only knows span/k
    fine = np.abs(np.fft.rfft(grid, PAD * GRID)) ** 2
    lo, hi = PAD * max(peak - 1, 1), PAD * (peak + 1) + 1
    k = (lo + int(np.argmax(fine[lo:hi]))) / PAD
    span = edges[-1] - edges[0]
    amplitude = float(np.sqrt(2.0 * share) * grid.std())
    return float(span / k), share, amplitude


def sensor_scales(series: Series, model: CraneModel, r: np.ndarray, keep: np.ndarray,
                  channel: int) -> list[tuple[str, float, float]]:
    """(measured channel, scale error, R²) per channel, best first: how well "channel c reads
    (1 + s) times the truth" explains residual r of equation `channel` — the generalised force a
    reading off by a factor leaves is the force's change under rescaling that reading."""
    base = _scaled(series, model, residuals.generalised_forces(series, model, True))[:, channel]
    out = []
    for c, name in enumerate(CHANNELS):
        if not series.measured[c]:
            continue
        y = series.y.copy()
        y[:, c] *= 1.0 + SCALE_STEP
        moved = _scaled(series, model, residuals.generalised_forces(
            residuals.with_channels(series, y), model, True))
        d = lowpass((moved[:, channel] - base)[:, None] / SCALE_STEP)[keep, 0]
        gain = float(np.dot(d, r) / max(np.dot(d, d), 1e-300))
        r2 = 1.0 - float(np.sum((r - gain * d) ** 2) / max(np.sum((r - r.mean()) ** 2), 1e-300))
        # rescaling the reading by 1 − gain cancels the residual: to first order the reading is
        # (1 + gain) times the truth
        out.append((name, gain, r2))
    out.sort(key=lambda item: -item[2])
    return out


def _scaled(series: Series, model: CraneModel, forces: np.ndarray) -> np.ndarray:
    """Generalised forces in readable units: drive volts for x and γ, swing accelerations
    (torque over m L²) for φ and θ."""
    p = model.params()
    inertia = p[ix.M_LOAD] * float(np.mean(series.L)) ** 2
    return forces / np.array([p[ix.M_TROLLEY] * p[ix.KMX], p[ix.J0] * p[ix.KMG], inertia,
                              inertia])


def analyse(series: Series, model: CraneModel, wins: Windows, pred: np.ndarray,
            ratio: np.ndarray, propose: bool = False) -> dict:
    """The `unexplained` document of a model that does not predict to the noise floor;
    `ratio` (4,) is each channel's prediction error over that channel's noise floor.
    `propose`: look for the missing term's form (discovery.py) where the residual is clear."""
    keep = np.zeros(len(series), dtype=bool)
    keep[EDGE:len(series) - EDGE] = True
    excess = channel_excess(series, model, wins, pred)
    c = int(np.argmax(np.where(series.measured, excess, -np.inf)))
    r = lowpass(_scaled(series, model, residuals.generalised_forces(series, model, True))
                 )[keep, c]
    values = {name: v[keep] for name, v in variables(series).items()}
    direct = depends_on(r, values)
    sensor = sensor_scales(series, model, r, keep, c)[0]
    top_share = direct[0][1] if direct else 0.0
    is_sensor = sensor[2] >= SENSOR_R2 and sensor[2] > top_share
    ranked = ([sensor[0]] if is_sensor else []) + [n for n, _ in direct if not
                                                   (is_sensor and n == sensor[0])]
    proposal = None
    if propose and excess[c] >= MIN_EXCESS:
        from antiswing.ident import discovery  # scikit-learn only when there is a form to find
        proposal = discovery.propose(series, model, wins, c)
        if is_sensor:  # a reading's scale, or the force it mimics: the better one held out
            reading = discovery.propose_sensor(series, model, wins, sensor[0], sensor[1])
            if proposal is None or reading["error_reduction"] > proposal["error_reduction"]:
                proposal = reading
    return {"channel": CHANNELS[c], "times_floor": float(ratio[c]),
            "equation_excess": {name: float(v) for name, v, seen in
                                zip(CHANNELS, excess, series.measured) if seen},
            "depends_on": ranked,
            "dependence": [{"variable": n, "share": round(s, 4)} for n, s in direct],
            "signature": (_faint(CHANNELS[c], excess[c]) if excess[c] < MIN_EXCESS
                          else _sensor_signature(sensor) if is_sensor
                          else _force_signature(CHANNELS[c], r, values)),
            "proposal": proposal}


def _faint(channel: str, excess: float) -> str:
    return (f"no equation's residual stands out from what the model itself leaves (largest: "
            f"{channel}, {excess:.1f}× the model twin's): the prediction errors show the missing "
            f"effect but the residual at the measured states is too faint to give its form; "
            f"a longer or livelier recording will")


def _sensor_signature(sensor: tuple[str, float, float]) -> str:
    name, gain, r2 = sensor
    side = "high" if gain > 0 else "low"
    return (f"the {name} reading is about {100 * abs(gain):.0f} % {side}: the force the "
            f"equations lack is what rescaling that reading by {1 - gain:.3f} removes "
            f"({100 * r2:.0f} % of it), a sensor scale error, not physics of the crane")


def _force_signature(channel: str, r: np.ndarray, values: dict) -> str:
    """One sentence from the residual's shape: periodic along the travel, direction, speed,
    conservative or dissipative, following the command."""
    unit = "V" if channel in ("x", "gamma") else "rad/s²"
    position, rate = values[channel], values[f"{channel}_dot"]
    wavelength, share, amplitude = spatial_period(position, r)
    parts = []
    if share >= PERIODIC_SHARE and wavelength <= np.ptp(position) / 2:
        parts.append(f"that repeats every {wavelength:.3f} {_POSITION_UNIT[channel]} of "
                     f"travel (amplitude {amplitude:.2f} {unit})")
    moving = np.abs(rate) > STANDSTILL
    plus, minus = r[moving & (rate > 0)], r[moving & (rate < 0)]
    spread = max(float(r.std()), 1e-300)
    directional = plus.size and minus.size and abs(plus.mean() - minus.mean()) > \
        DIRECTION_SHARE * spread
    speed = explained_share(np.abs(rate), r) >= MIN_SHARE
    follows = {"position": explained_share(position, r), "rate": explained_share(rate, r)}
    if directional:
        tail = [("depends on speed" if speed else "independent of speed"),
                f"differs with direction ({plus.mean():+.2f} {unit} moving +, "
                f"{minus.mean():+.2f} {unit} moving −)"]
    else:
        tail = ["depends on speed, not direction" if speed
                else "independent of speed and direction"]
    kind = ("conservative (follows the position, not the rate)"
            if follows["position"] > follows["rate"] else
            "dissipative (follows the rate, not the position)")
    command = f"u_{channel}" if channel in ("x", "gamma") else None
    if command and explained_share(values[command], r) >= max(follows.values()):
        kind += "; it follows the command"
    what = " ".join([_PART[channel]] + parts)
    return f"{what}, {', '.join(tail)}; {kind}"
