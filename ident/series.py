"""Measured data as the workbench needs it: validated channels, inputs, rates, gaps.

Unmeasured channels: a planar gantry crane has no slew axis and no out-of-plane swing sensor,
and its recordings hold γ and θ as constant zeros. A channel is unmeasured when the sidecar
says so (`"recording": {"unmeasured": ["gamma", "theta"]}`) or when it is exactly constant over
the whole recording (no sensor reads the same count for minutes; a still axis with a real
encoder still shows its noise or a single count step when the crane moves). The model still
runs on all axes; unmeasured channels are left out of fit percent, residual tests and
candidates.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
from scipy.signal import savgol_filter

from antiswing.config import CraneConfig
from antiswing.errors import ConfigError, IdentificationError, InputError
from antiswing.ident.estimate import channel_noise, stretches
from antiswing.recording import CHANNELS, Recording, read_recording
from antiswing.sim.effects import specs_from_config

INPUTS = ("u_x", "u_gamma")
REQUIRED = ("t",) + CHANNELS + INPUTS
# Savitzky-Golay differentiation: 11 samples (0.1 s at 100 Hz) of a cubic pass the swing
# (0.5 Hz) and the reference (<= 0.33 Hz) untouched while averaging quantisation steps away.
SMOOTH_WINDOW = 11
SMOOTH_ORDER = 3
JITTER = 0.25      # recordings analysed together: sample intervals at most 25 % apart
# An interval over 1.5 median intervals has at least one sample missing: a gap. Shorter ones
# are jitter (a tick late by half its period, the next one on time), and a stretch whose
# intervals are not all within UNIFORM of the median is put on a uniform grid (_on_grid).
GAP = 1.5
UNIFORM = 1e-3
MIN_SECONDS = 4.0  # two swing periods: less cannot separate swing from drive effects
# Sample intervals the workbench can work with: rates are differences over dt, so a dt of
# 1e-300 s overflows; beyond half a second a 2 s swing period has four samples.
DT_RANGE = (1.0e-5, 0.5)


@dataclasses.dataclass(frozen=True)
class Series:
    """One recording on a (nearly) uniform grid; y are x, γ, φ, θ as measured, u the commands."""

    t: np.ndarray            # (N,)
    y: np.ndarray            # (N, 4)
    u: np.ndarray            # (N, 2), held from each sample to the next
    L: np.ndarray            # (N,) cable length (nominal when the recording has no L column)
    config: CraneConfig
    dt: float
    gap_after: np.ndarray    # (N,) bool: the interval k -> k+1 is a gap
    yd: np.ndarray           # (N, 4) smoothed rates of the measured channels
    ydd: np.ndarray          # (N, 4) smoothed accelerations
    L_dot: np.ndarray        # (N,) cable length rate (zero without hoisting)
    L_ddot: np.ndarray       # (N,)
    extra: dict = dataclasses.field(default_factory=dict)  # other columns (x_ref, ...)
    # (4,) bool: the channels a sensor measured (unmeasured ones are constant placeholders)
    measured: np.ndarray = dataclasses.field(default_factory=lambda: np.ones(4, dtype=bool))
    # (N,) int: which recording each sample came from, when several were joined (`join`)
    part: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.t)

    @functools.cached_property
    def noise(self) -> np.ndarray:
        """(4,) each channel's white measurement noise σ (estimate.channel_noise), computed
        once: a fit asks for it at every prediction, hundreds of times per diagnose."""
        sigma = channel_noise(self.y)
        sigma.setflags(write=False)
        return sigma

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def slice(self, start: int, stop: int) -> "Series":
        """Samples start..stop-1 as a series of their own."""
        cut = {k: v[start:stop] for k, v in self.extra.items()}
        arrays = {name: getattr(self, name)[start:stop]
                  for name in ("t", "y", "u", "L", "gap_after", "yd", "ydd", "L_dot", "L_ddot")}
        part = None if self.part is None else self.part[start:stop]
        return dataclasses.replace(self, extra=cut, part=part, **arrays)

    @property
    def measured_names(self) -> tuple[str, ...]:
        return tuple(c for c, seen in zip(CHANNELS, self.measured) if seen)


def _column(columns: dict, name: str) -> np.ndarray:
    return np.asarray(columns[name], dtype=float)


def from_columns(columns: dict, config: CraneConfig | None, source: str = "recording",
                 min_seconds: float = MIN_SECONDS, unmeasured=()) -> Series:
    """Validate columns made in memory (docs/formats.md §2) into a Series; every problem is
    named. A recording read from a file was validated by its reader: `load` skips this.
    `unmeasured`: channels declared as not measured (the sidecar's `recording.unmeasured`)."""
    missing = [name for name in REQUIRED if name not in columns]
    if missing:
        raise IdentificationError(f"{source}: missing column(s) {', '.join(missing)} "
                                  f"(needs {','.join(REQUIRED)})")
    t = _column(columns, "t")
    for name in REQUIRED:
        values = _column(columns, name)
        if values.shape != t.shape:
            raise IdentificationError(f"{source}: column {name} has {values.size} rows, t has "
                                      f"{t.size}")
        _require_finite(name, values, source)
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        raise IdentificationError(f"{source}: t does not increase at data row {back[0] + 2} "
                                  f"(t = {t[back[0]]:.6g} then {t[back[0] + 1]:.6g})")
    return _series(columns, config, source, min_seconds, unmeasured)


def _series(columns: dict, config: CraneConfig | None, source: str,
            min_seconds: float = MIN_SECONDS, unmeasured=()) -> Series:
    """The Series of columns already checked (present, equally long, finite, t increasing):
    what the workbench needs beyond a valid recording (crane parameters, enough seconds, a
    usable sample interval, effects it knows)."""
    if config is None:
        raise IdentificationError(f"{source}: no crane parameters (no sidecar JSON and no "
                                  f"--config)")
    t = _column(columns, "t")
    data = {name: _column(columns, name)
            for name in CHANNELS + INPUTS + (("L",) if "L" in columns else ())}
    if "L" in data:   # a recording may leave a column other than the required ones NaN
        if data["L"].shape != t.shape:
            raise IdentificationError(f"{source}: column L has {data['L'].size} rows, t has "
                                      f"{t.size}")
        _require_finite("L", data["L"], source)
    steps = np.diff(t)
    if t.size < 2 or t[-1] - t[0] < min_seconds:
        seconds = t[-1] - t[0] if t.size >= 2 else 0.0
        raise IdentificationError(f"{source}: {seconds:.2f} s of data is too short to fit; "
                                  f"needs at least {min_seconds:g} s")
    dt = float(np.median(steps))
    if not DT_RANGE[0] <= dt <= DT_RANGE[1]:
        raise IdentificationError(f"{source}: the median sample interval is {dt:.3g} s; the "
                                  f"workbench needs {DT_RANGE[0]:g}-{DT_RANGE[1]:g} s")
    _check_effects(config, source)
    data["L"] = data.get("L", np.full(t.shape, config.crane.cable_length_m))
    data.update({k: np.asarray(v, dtype=float) for k, v in columns.items()
                 if k not in REQUIRED and k != "L" and _numeric(v)
                 and np.shape(v) == t.shape})
    t, data, gap_after, dt = _on_grid(t, data, dt)
    L = data.pop("L")
    extra = {k: data.pop(k) for k in list(data) if k not in CHANNELS + INPUTS}
    y = np.stack([data[c] for c in CHANNELS], axis=1)
    measured = _measured(y, unmeasured, source)
    yd, ydd = _smoothed_rates(y, dt, gap_after)
    if np.ptp(L) > 0.0:
        L_dot, L_ddot = (rates[:, 0] for rates in _smoothed_rates(L[:, None], dt, gap_after))
    else:
        L_dot, L_ddot = np.zeros_like(L), np.zeros_like(L)
    return Series(t=t, y=y, u=np.stack([data[c] for c in INPUTS], axis=1), L=L, config=config,
                  dt=dt, gap_after=gap_after, yd=yd, ydd=ydd, L_dot=L_dot, L_ddot=L_ddot,
                  extra=extra, measured=measured)


def _on_grid(t: np.ndarray, data: dict, dt: float
             ) -> tuple[np.ndarray, dict, np.ndarray, float]:
    """(t, columns, gap_after, dt) with every stretch between gaps on a uniform grid: the
    workbench integrates and differentiates over dt, and a jittered time stamp read as on the
    grid moves a trolley at 0.3 m/s by 0.6 mm per 2 ms of jitter, far above an encoder's
    noise. The grid's step is the mean interval inside the stretches (the median of jittered
    intervals is off by a fraction of a percent: 4 samples in 1 000). Measurements are
    interpolated linearly at the grid's times; each grid step takes the command of the sample
    stamped nearest to it (the command it held over that step). A recording already on its
    grid is kept sample for sample."""
    steps = np.diff(t)
    gap_after = np.append(steps > GAP * dt, False)
    if np.all(np.abs(steps - dt) <= UNIFORM * dt):
        return t, data, gap_after, dt
    dt = float(steps[~gap_after[:-1]].mean())
    times, columns, gaps = [], {name: [] for name in data}, []
    for a, b in stretches(gap_after):
        # as many grid points as samples where the jitter does not add up (the last one may
        # lie past the last sample by less than half a step: held at its value)
        kept = bool(np.all(np.abs(steps[a:b - 1] - dt) <= UNIFORM * dt))  # on its grid
        if kept:
            grid, nearest = t[a:b], np.arange(b - a)
        else:
            grid = t[a] + dt * np.arange(round((t[b - 1] - t[a]) / dt) + 1)
            after = np.clip(np.searchsorted(t[a:b], grid), 1, max(b - a - 1, 1))
            nearest = after - (grid - t[a:b][after - 1] < t[a:b][after] - grid)
        for name, values in data.items():
            part = values[a:b]
            columns[name].append(part[nearest] if name in INPUTS or kept
                                 else np.interp(grid, t[a:b], part))
        times.append(grid)
        gaps.append(np.arange(len(grid)) == len(grid) - 1)
    gap_after = np.concatenate(gaps)
    gap_after[-1] = False
    return (np.concatenate(times), {name: np.concatenate(v) for name, v in columns.items()},
            gap_after, dt)


def _measured(y: np.ndarray, unmeasured, source: str) -> np.ndarray:
    """(4,) bool: channels neither declared unmeasured nor exactly constant."""
    if isinstance(unmeasured, str) or not all(isinstance(c, str) for c in unmeasured):
        raise IdentificationError(f"{source}: recording.unmeasured must be a list of channel "
                                  f"names ({', '.join(CHANNELS)}), got {unmeasured!r}")
    unknown = [c for c in unmeasured if c not in CHANNELS]
    if unknown:
        raise IdentificationError(f"{source}: recording.unmeasured names {', '.join(unknown)}; "
                                  f"the channels are {', '.join(CHANNELS)}")
    measured = np.ptp(y, axis=0) > 0.0
    measured[[CHANNELS.index(c) for c in unmeasured]] = False
    return measured


def _require_finite(name: str, values: np.ndarray, source: str) -> None:
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise IdentificationError(f"{source}: column {name} is not a finite number in "
                                  f"{bad.size} row(s), first at data row {bad[0] + 1}")


def _check_effects(config: CraneConfig, source: str) -> None:
    """The parameter file's `effects` section, checked against the vocabulary here, once: every
    command refuses the same file (identify friction, which leaves effects out, ignored it)."""
    try:
        specs_from_config(config.effects)
    except (ConfigError, InputError) as exc:
        raise IdentificationError(f"{source}: the parameter file's effects section: {exc}") \
            from exc


def _smoothed_rates(y: np.ndarray, dt: float, gap_after: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """First and second Savitzky-Golay derivatives of (N, C) samples, each stretch between
    gaps on its own (smooth_stretches)."""
    return (smooth_stretches(y, gap_after, deriv=1, dt=dt),
            smooth_stretches(y, gap_after, deriv=2, dt=dt))


def smooth_stretches(y: np.ndarray, gap_after: np.ndarray, deriv: int = 0,
                     dt: float = 1.0) -> np.ndarray:
    """The Savitzky-Golay smoothing (deriv 0) or derivative of (N, C) samples, each stretch
    between gaps on its own: a stencil across a gap would read the jump there as motion.
    Stretches too short for the stencil keep their samples (deriv 0) or get plain
    differences; a stretch of one or two samples has no rate (0)."""
    out = np.array(y, dtype=float) if deriv == 0 else np.zeros_like(y, dtype=float)
    for a, b in stretches(gap_after):
        part = y[a:b]
        if len(part) >= SMOOTH_WINDOW:
            out[a:b] = savgol_filter(part, SMOOTH_WINDOW, SMOOTH_ORDER, deriv=deriv, delta=dt,
                                     axis=0)
        elif deriv and len(part) >= 3:
            rate = np.gradient(part, dt, axis=0)
            out[a:b] = rate if deriv == 1 else np.gradient(rate, dt, axis=0)
    return out


def _numeric(values) -> bool:
    try:
        np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


def load(path, config: CraneConfig | None = None) -> Series:
    """Read a recording (CSV + sidecar) into a validated Series; `config` overrides the sidecar."""
    recording: Recording = read_recording(path)   # validated there, not again here
    return _series(recording.data, config or recording.config, source=str(path),
                   unmeasured=recording.meta.get("unmeasured", ()))


JOIN_GAP_S = 1.0  # the recordings laid end to end with this much nothing between them


def join(parts: list[Series], sources: list[str] | None = None) -> Series:
    """Several recordings of one crane as one series: laid end to end in time with a gap of
    JOIN_GAP_S between them (no horizon window spans it, rates are smoothed per recording),
    `part` telling which recording each sample came from. The first one's parameter file holds
    for all; a channel is unmeasured when no recording measured it."""
    if len(parts) == 1:
        return parts[0]
    sources = sources or [f"recording {k + 1}" for k in range(len(parts))]
    dt = parts[0].dt
    for series, source in zip(parts[1:], sources[1:]):
        if abs(series.dt - dt) > JITTER * dt:
            raise IdentificationError(f"{source}: sampled every {series.dt:.4g} s, "
                                      f"{sources[0]} every {dt:.4g} s: recordings analysed "
                                      f"together need one sample interval")
    extras = set.intersection(*(set(series.extra) for series in parts))
    columns: dict[str, list] = {name: [] for name in ("t", *CHANNELS, *INPUTS, "L", *extras)}
    offset = 0.0
    for series in parts:
        columns["t"].append(series.t - series.t[0] + offset)
        offset = columns["t"][-1][-1] + JOIN_GAP_S
        for i, c in enumerate(CHANNELS):
            columns[c].append(series.y[:, i])
        for j, u in enumerate(INPUTS):
            columns[u].append(series.u[:, j])
        columns["L"].append(series.L)
        for name in extras:
            columns[name].append(series.extra[name])
    never = [c for i, c in enumerate(CHANNELS) if not any(s.measured[i] for s in parts)]
    joined = from_columns({k: np.concatenate(v) for k, v in columns.items()}, parts[0].config,
                          source=", ".join(sources), unmeasured=never)
    part = np.concatenate([np.full(len(s), k) for k, s in enumerate(parts)])
    return dataclasses.replace(joined, part=part)


def parts(series: Series) -> list[Series]:
    """The recordings a joined series was made of (the series itself when it is one)."""
    if series.part is None:
        return [series]
    bounds = np.concatenate([[0], np.flatnonzero(np.diff(series.part)) + 1, [len(series)]])
    return [dataclasses.replace(series.slice(a, b), part=None)
            for a, b in zip(bounds[:-1], bounds[1:])]
