"""What a controller's parameters may be, and whether the law they make can work on a crane.

Two gates stand in front of every controller make_controller() builds, so the daemon's
PUT /api/controller and its rebuild of the running law for a new cable (PUT /api/crane) both
pass them:

1. Bounds (COMMON, LAWS): every parameter has a unit and a range a laboratory crane allows. The gains
   are in the paper's normalised units (x in cable lengths, τ = t/T), so one range holds for every
   crane; the ranges are an outer box that catches typos and unit mistakes, not a design rule.
   A value outside is an InputError "params.NAME: …" with the unit and the range.
2. The closed loop (check_closed_loop): inside the box, a combination can still be unstable. The
   law's linearised closed loop on the current crane, as it runs (sampled at 100 Hz, encoder
   rates through the rate filter, the delay line interpolating between ticks; see
   linear_loop.sampled_roots), must have every root decaying at least DECAY_MIN per swing
   period and its dominant swing damped with ζ ≥ ZETA_MIN. The crane enters through its swing
   period T: the 10 ms tick and the rate filter are a larger fraction of a short cable's period.

The fuzzy law is not linear; it is checked through its linearisation around zero: the swing PD
of its one-sided slopes at φ = φ′ = 0 (for the generated table, the mapped delay controller's
equivalent gains Kp_s = Kv·Kφ·slope, Kd_s = Kv·Kφ̇·slope). Every combination of left and right
slopes must pass. That covers small swings only: away from zero the table may be steeper (the
generated one is twice as steep in φ beyond 2/3 φmax); the maneuver tests run the fuzzy law on
the nonlinear crane.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from antiswing.control.fuzzy import FuzzyLaw, peaks
from antiswing.errors import InputError

TICK_S = 0.01   # the daemon's and the simulator's 100 Hz control period (loop.PERIOD_S)

# Thresholds of the closed-loop check, in normalised time (per swing period T). The check is a
# necessary condition (the law cannot run away, and it damps), not a performance guarantee.
# ZETA_MIN: at ζ = 0.05 a linear swing still loses a quarter of its amplitude per cycle
#   (e^(−2πζ) = 0.73). It is as high as the paper's own gains allow: its second delay point
#   (Kdel = 0.33, τdel = 0.31) has a pair at ζ = 0.058 in our sign convention. Lower damping
#   has no margin left for what the linear model leaves out: on the simulated crane with the
#   paper's stiction that point's swing already decays at a quarter of its linear rate once it
#   nears the compensation's dead zone (tests/control/test_controller_bounds.py measures it).
# DECAY_MIN: every mode, oscillating or not, must decay e-fold within five swing periods; an
#   overdamped PD (kd ≫ 2√kp) otherwise leaves the trolley creeping for minutes.
# DOMINANCE: near the optimum of a damping map two pole pairs decay almost equally fast (the
#   design puts them there); every pair decaying within 25 % of the slowest counts as dominant
#   and the least damped of them is the law's ζ, so a tie cannot hide a poorly damped pair.
ZETA_MIN = 0.05
DECAY_MIN = 0.2
DOMINANCE = 1.25


@dataclasses.dataclass(frozen=True)
class Param:
    """A numeric parameter: its default, unit and allowed range [low, high] (open at low when
    `low_open`)."""

    default: float | None
    low: float
    high: float
    unit: str
    low_open: bool = False

    def range_text(self) -> str:
        return f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}] {self.unit}"

    def check(self, name: str, value) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating,
                                                             np.integer)):
            raise InputError(f"params.{name}: must be a number in {self.unit}, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise InputError(f"params.{name}: must be a finite number in {self.unit}, "
                             f"got {value}")
        below = value <= self.low if self.low_open else value < self.low
        if below or value > self.high:
            raise InputError(f"params.{name}: {value:g} is outside {self.range_text()}")
        return value


# The swing laws' gains are bounded by the drive: the paper's crane (10 V, Kmx = 1 m/s²/V,
# L = 0.9 m) delivers about 40 normalised units of action (Kmx·V_limit·T²/L). A swing gain that
# asks for that at a 1° swing (|Kp_s| = 2000 per rad; |Kd_s| = 400 per rad/τ, the rate of a 1°
# swing being 2π·0.0175) turns the law into a relay on encoder noise: nothing a design needs.
TAU_DEL = Param(None, 0.0, 1.0, "swing periods T", low_open=True)   # (0, 1]: one period covers
#   the maps (Figs. 6, 8 reach 0.3 and 0.6); a longer delay feeds back a swing cycles old
COMMON = {
    # √kp, the tracking loop's natural frequency, from a sixth of the swing's (2π rad/τ) to
    # eight times it: slower, the trolley cannot follow a one-period transfer (43); faster, a
    # 100 Hz tick is a tenth of its cycle on a short cable
    "kp": Param(100.0, 1.0, 2500.0, "1/τ² (normalised: x/L, τ = t/T)"),
    # the tracking damping kd/(2√kp) from 0.05 (kp = 1) to 5 (kp = 2500); the closed-loop
    # check refuses the ill-damped corners
    "kd": Param(20.0, 0.1, 500.0, "1/τ (normalised)"),
    # 0: the bare backward difference; 0.25 s is an eighth of the paper's period: a longer
    # filter is no longer a rate but a lag (the check counts it)
    "rate_filter_s": Param(0.02, 0.0, 0.25, "s"),
    # the rotation law divides by the radius: below 1 cm that is L/x = 90 on the paper's crane;
    # 1 m is the jib's whole reach (the soft limits default to 0.05-1.2 m)
    "x_floor_m": Param(0.05, 0.01, 1.0, "m"),
    # the zero-speed band (20): from about one encoder count per tick (1.6e-4 m/s on the
    # paper's trolley) to 0.1 m/s, beyond which real motion would be treated as standstill
    "comp_zero_band": Param(0.002, 1e-4, 0.1, "m/s or rad/s"),
    # A of (19): at 1 /V the stiction term needs more than the breakaway itself to switch; at
    # 1000 /V it switches on a millivolt of noise (a relay)
    "comp_slope": Param(20.0, 1.0, 1000.0, "1/V"),
}
LAWS = {
    "none": {},
    "pd": {},
    # None: designed by damping.py (the best-damped point of the map)
    "delay": {"k_del": Param(None, -2000.0, 2000.0, "normalised action per rad"),
              "tau_del": TAU_DEL},
    # the reference moves by Kdel·φd cable lengths; the action is about Kdel·225·φ at the
    # default PD, so |Kdel| = 10 asks the drive's 40 units at a 1° swing
    "delay2": {"k_del": Param(None, -10.0, 10.0, "cable lengths per rad"), "tau_del": TAU_DEL},
    "swing_pd": {"kp_swing": Param(None, -2000.0, 2000.0, "normalised action per rad"),
                 "kd_swing": Param(None, -400.0, 400.0, "normalised action per rad/τ")},
    # a, b as the tuner keeps them (sets narrower than 2 % of the universe make a relay); Kφ
    # saturates the input at 1/Kφ rad: 0.57° to 115°; Kφ̇ likewise 0.1 to 20 rad/τ; |Kv| is the
    # largest action the law asks: ten times the paper's drive
    "fuzzy": {"rules": None,
              "a": Param(1 / 3, 0.02, 0.96, "(peak of PS on [-1, 1])"),
              "b": Param(2 / 3, 0.04, 0.98, "(peak of PM on [-1, 1])"),
              "k_phi": Param(None, 0.5, 100.0, "1/rad"),
              "k_phid": Param(None, 0.05, 10.0, "τ/rad"),
              "k_v": Param(None, -400.0, 400.0, "normalised action")},
}
SET_GAP = 0.02   # b − a at least: the PS and PM sets must not merge


def defaults(name: str) -> dict:
    """Every parameter of a law with its default (None: designed)."""
    common = {key: param.default for key, param in COMMON.items()}
    law = {key: (param.default if isinstance(param, Param) else param)
           for key, param in LAWS[name].items()}
    return {**common, "friction_compensation": False, **law}


def check_params(name: str, params: dict) -> dict:
    """The law's parameters merged over its defaults, each checked against its range."""
    if name not in LAWS:
        raise InputError(f"name: unknown controller {name!r} (expected one of "
                         f"{', '.join(LAWS)})")
    specs = {**COMMON, **LAWS[name]}
    merged = defaults(name)
    for key, value in params.items():
        if key not in merged:
            raise InputError(f"params.{key}: unknown parameter for controller {name!r} "
                             f"(known: {', '.join(sorted(merged))})")
        if key == "friction_compensation":
            if not isinstance(value, bool):
                raise InputError(f"params.friction_compensation: must be true or false, "
                                 f"got {value!r}")
            merged[key] = value
        elif key == "rules" or value is None:
            merged[key] = value
        else:
            merged[key] = specs[key].check(key, value)
    if name == "fuzzy" and merged["b"] < merged["a"] + SET_GAP:
        raise InputError(f"params.b: {merged['b']:g} must exceed params.a = {merged['a']:g} "
                         f"by at least {SET_GAP} (the PS and PM sets would merge)")
    return merged


# --- the closed-loop check ------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class LoopDamping:
    """What the sampled closed loop does, in normalised time (per swing period)."""

    zeta: float          # the least-damped dominant pair's ζ (1.0 when nothing oscillates)
    root: complex        # that pair's upper root
    slowest: complex     # the root with the largest real part

    @property
    def acceptable(self) -> bool:
        return self.slowest.real <= -DECAY_MIN and self.zeta >= ZETA_MIN

    def describe(self) -> str:
        if self.slowest.real >= 0:
            return (f"be unstable: a closed-loop root at s = {_root_text(self.slowest)} "
                    f"per swing period grows as e^({self.slowest.real:.3g} t/T)")
        if self.slowest.real > -DECAY_MIN:
            s = self.slowest
            kind = f"a swing damped with ζ = {-s.real / abs(s):.3f}" if abs(s.imag) > 1e-9 \
                else "a mode"
            return (f"leave {kind} decaying as e^({s.real:.3g} t/T) (s = {_root_text(s)} per "
                    f"swing period; at least e^(-{DECAY_MIN} t/T) needed)")
        return (f"damp its dominant swing with ζ = {self.zeta:.3f} (s = {_root_text(self.root)}"
                f" per swing period; ζ ≥ {ZETA_MIN} needed)")


def _root_text(s: complex) -> str:
    return f"{s.real:.3g} ± {abs(s.imag):.3g}i" if abs(s.imag) > 1e-9 else f"{s.real:.3g}"


def loop_damping(roots: np.ndarray) -> LoopDamping:
    """LoopDamping of a set of closed-loop roots (non-finite ones, far left, are ignored)."""
    roots = roots[np.isfinite(roots)]
    if not len(roots):
        raise InputError("params: the closed loop could not be evaluated (no finite root)")
    slowest = complex(roots[np.argmax(roots.real)])
    pairs = roots[roots.imag > 1e-9]
    if not len(pairs):
        return LoopDamping(1.0, slowest, slowest)
    slowest_pair = pairs.real.max()
    dominant = pairs[pairs.real >= slowest_pair - (DOMINANCE - 1) * abs(slowest_pair)]
    zeta = -dominant.real / np.abs(dominant)
    worst = int(np.argmin(zeta))
    return LoopDamping(float(zeta[worst]), complex(dominant[worst]), slowest)


def fuzzy_equivalents(law: FuzzyLaw) -> list[tuple[float, float]]:
    """(Kp_s, Kd_s) of the fuzzy law's linearisation at zero, one per combination of one-sided
    slopes (the table's rules around (ZO, ZO) over the set widths a)."""
    centres = peaks(law.a, law.b)[np.asarray(law.rules, dtype=int)]
    mid = centres[3, 3]
    phi_slopes = {(centres[4, 3] - mid) / law.a, (mid - centres[2, 3]) / law.a}
    rate_slopes = {(centres[3, 4] - mid) / law.a, (mid - centres[3, 2]) / law.a}
    return [(law.k_v * law.k_phi * sp, law.k_v * law.k_phid * sd)
            for sp in sorted(phi_slopes) for sd in sorted(rate_slopes)]


def linear_laws(name: str, p: dict, fuzzy: FuzzyLaw | None = None) -> list:
    """The linear_loop.Law(s) the sampled loop model stands for (several for a fuzzy law's
    slopes)."""
    from antiswing.control import linear_loop as ll   # numba and scipy: a second to import

    if name in ("none", "pd"):
        return [ll.Law(ll.LAW_NONE)]
    if name == "delay":
        return [ll.Law(ll.LAW_DELAY, k_del=p["k_del"], tau_del=p["tau_del"])]
    if name == "delay2":
        return [ll.Law(ll.LAW_DELAY2, k_del=p["k_del"], tau_del=p["tau_del"])]
    if name == "swing_pd":
        return [ll.Law(ll.LAW_SWING_PD, kp_swing=p["kp_swing"], kd_swing=p["kd_swing"])]
    if fuzzy.rules[3][3] != 3:
        raise InputError("params.rules: the rule for (ZO, ZO) must be ZO: any other output is a "
                         "swing action at rest, which pushes the trolley off its target")
    return [ll.Law(ll.LAW_SWING_PD, kp_swing=kp_s, kd_swing=kd_s)
            for kp_s, kd_s in fuzzy_equivalents(fuzzy)]


def closed_loop(law, kp: float, kd: float, rate_filter_s: float,
                period_s: float) -> LoopDamping:
    """LoopDamping of one linear_loop.Law on a crane of swing period `period_s`."""
    from antiswing.control import linear_loop as ll

    try:
        roots = ll.sampled_roots(law, kp, kd, TICK_S / period_s, rate_filter_s / period_s)
    except (np.linalg.LinAlgError, ValueError, FloatingPointError, OverflowError) as exc:
        raise InputError(f"params: the closed loop could not be evaluated ({exc})") from exc
    return loop_damping(roots)


def check_closed_loop(name: str, p: dict, period_s: float, length_m: float,
                      fuzzy: FuzzyLaw | None = None, given=()) -> LoopDamping:
    """The worst LoopDamping of the law on this crane; an InputError naming the parameters and
    the damping when it is unstable or badly damped (`given`: the keys the caller chose, the
    others are marked as designed or default)."""
    results = [closed_loop(law, p["kp"], p["kd"], p["rate_filter_s"], period_s)
               for law in linear_laws(name, p, fuzzy)]
    worst = min(results, key=lambda r: (r.acceptable, -r.slowest.real, r.zeta))
    if not worst.acceptable:
        raise InputError(f"params: {name} with {_gains_text(name, p, fuzzy, given)}, on this "
                         f"crane (L = {length_m:g} m, T = {period_s:.3g} s, 100 Hz, rate filter "
                         f"{p['rate_filter_s']:g} s), would {worst.describe()}")
    return worst


def _gains_text(name: str, p: dict, fuzzy: FuzzyLaw | None, given) -> str:
    keys = [key for key in LAWS[name] if key != "rules"] + ["kp", "kd"]
    values = {**p, **(fuzzy.params() if fuzzy is not None else {})}
    designed = name in ("delay", "delay2", "swing_pd")

    def origin(key):
        if key in given:
            return ""
        return " (designed)" if designed and key in LAWS[name] else " (default)"

    text = ", ".join(f"{key} = {values[key]:.4g}{origin(key)}" for key in keys)
    if fuzzy is not None:
        equivalents = fuzzy_equivalents(fuzzy)
        text += " (linearised at zero: kp_swing, kd_swing = " + "; ".join(
            f"{kp_s:.4g}, {kd_s:.4g}" for kp_s, kd_s in equivalents) + ")"
    return text
