"""The paper's least-squares friction identification, eqs. (23)-(25), on one drive.

Regression y(k) = φ(k)ᵀΘ with Θ = [b⁺, b⁻, c⁺, c⁻] in volts (the paper's b/Km, c/Km), solved as
Θ = (ΦᵀΦ)⁻¹ΦᵀY (the estimator eq. (25) means; it is printed with Y and Φ swapped). Choices,
each checked by tests/ident/test_friction_ls.py against a simulated crane of known friction:

- Signs. Friction Ff [V] points along the motion (so that u = V + Ff, eq. (22), cancels it):
  Ff = (c⁺ + b⁺ẋ)η + (−c⁻ + b⁻ẋ)ξ. From ẍ = Km(u − Ff) the regression is
  y = ẍ/Km − u = −Ff, φ = [−ẋη, −ẋξ, −η, +ξ]. (The velocity of (24) is printed reversed.)
- Known terms. Eq. (1)-(3) keep only the small-swing, slow-motion terms; on a tower crane the
  load's reaction, the jib's x-dependent inertia and the Coriolis and centrifugal terms of a
  combined run are as large as the friction, and would be read as friction. So y is the
  residual drive force, in volts, of the full nonlinear model without friction at the measured
  state: y = (M(q) q̈ − b(q, q̇))_axis / (M·Kmx or J₀·Kmγ) − u = −Ff, which is eq. (23)'s
  ẍ/Km − u wherever eq. (1) holds.
- Filtering. "The output is filtered": rates and accelerations are the zero-phase
  Savitzky-Golay derivatives used by the whole workbench instead of the raw differences (24).
- Zero-velocity band. Samples with |ẋ| < `zero_band` (η = ξ = 0 in eq. (20)) carry no
  friction information in this regression and are left out.
"""

from __future__ import annotations

import numpy as np

from antiswing.config import CraneConfig, config_from_dict
from antiswing.errors import IdentificationError
from antiswing.ident.fitting import EDGE
from antiswing.ident.residuals import equation_residuals
from antiswing.ident.series import Series
from antiswing.sim.crane_model import CraneModel

DEFAULT_ZERO_BAND = {"x": 0.01, "gamma": 0.02}  # m/s, rad/s: well above differencing noise
PARAMS = ("viscous_pos_vs", "viscous_neg_vs", "coulomb_pos_v", "coulomb_neg_v")
MIN_SAMPLES_EACH_WAY = 20


def frictionless_model(config: CraneConfig) -> CraneModel:
    """The crane of `config` with no friction on either drive (and no effects)."""
    data = config.to_dict()
    data["friction"] = {a: {"coulomb_v": 0.0, "viscous_vs": 0.0} for a in ("x", "gamma")}
    data.pop("effects", None)
    return CraneModel(config_from_dict(data))


def regression(series: Series, axis: str, zero_band: float) -> tuple[np.ndarray, np.ndarray]:
    """(y, Φ) of eq. (23) over the samples outside the zero-velocity band."""
    channel = 0 if axis == "x" else 1
    at = slice(EDGE, len(series) - EDGE)
    y = equation_residuals(series, frictionless_model(series.config))[at, channel]
    vel = series.yd[at, channel]
    eta, xi = (vel > zero_band).astype(float), (vel < -zero_band).astype(float)
    if eta.sum() < MIN_SAMPLES_EACH_WAY or xi.sum() < MIN_SAMPLES_EACH_WAY:
        raise IdentificationError(
            f"identify friction: the {axis} drive moves outside the zero band ({zero_band:g}) "
            f"for {int(eta.sum())} samples forward and {int(xi.sum())} backward; needs "
            f"{MIN_SAMPLES_EACH_WAY} each way (a PD run on a persistently exciting reference)")
    moving = (eta + xi) > 0
    Phi = np.column_stack([-vel * eta, -vel * xi, -eta, xi])
    return y[moving], Phi[moving]


def identify(series: Series, axis: str = "x", zero_band: float | None = None) -> dict:
    """`antiswing identify friction`: the four friction parameters of one drive [V, V s/unit],
    their standard errors, and the regression's fit percent."""
    if axis not in ("x", "gamma"):
        raise IdentificationError(f"axis must be x or gamma, got {axis!r}")
    band = DEFAULT_ZERO_BAND[axis] if zero_band is None else float(zero_band)
    y, Phi = regression(series, axis, band)
    if not (np.isfinite(y).all() and np.isfinite(Phi).all()):
        raise IdentificationError(f"identify friction: the {axis} drive's regression is not "
                                  "finite (the recording's motion is beyond what the model can "
                                  "evaluate)")
    try:
        theta, *_ = np.linalg.lstsq(Phi, y, rcond=None)  # Θ = (ΦᵀΦ)⁻¹ΦᵀY, solved stably
        residual = y - Phi @ theta
        dof = max(len(y) - len(theta), 1)
        cov = np.linalg.pinv(Phi.T @ Phi) * (residual @ residual) / dof
    except np.linalg.LinAlgError as exc:
        raise IdentificationError(f"identify friction: the least-squares problem of the {axis} "
                                  f"drive cannot be solved ({exc})") from exc
    spread = np.linalg.norm(y - y.mean())
    fit = 100.0 * (1.0 - np.linalg.norm(residual) / spread) if spread > 0 else 0.0
    return {
        "axis": axis,
        "params": dict(zip(PARAMS, map(float, theta))),
        "stderr": dict(zip(PARAMS, map(float, np.sqrt(np.clip(np.diag(cov), 0, None))))),
        "fit_percent": float(fit),
        "samples": int(len(y)),
        "zero_band": band,
        "friction_section": {axis: {
            "coulomb_v": float(0.5 * (theta[2] + theta[3])),
            "viscous_vs": float(0.5 * (theta[0] + theta[1])),
            "coulomb_pos_v": float(theta[2]), "coulomb_neg_v": float(theta[3]),
            "viscous_pos_vs": float(theta[0]), "viscous_neg_vs": float(theta[1])}},
    }
