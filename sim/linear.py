"""The paper's simplified crane model (1)-(4), its normalised form (6)-(9) and the conversions.

States are ordered like the plant's coordinates, (x, γ, φ, θ, ẋ, γ̇, φ̇, θ̇); inputs are the motor
voltages u = (Vx, Vγ). Right-hand sides have python-control's update signature
`f(t, state, u, params) -> dstate`, so `control.nlsys(linear_rhs, states=8, inputs=2,
params=linear_params(cfg))` works as it stands; they also accept states of shape (8, N).

Model (1)-(4) assumes small swing, constant L and slow x, γ (the paper, section 2):

    ẍ + mt g φ = Kmx Vx                 mt = m/M
    L φ̈ + g φ − ẍ = 0
    (1 + Mr x²) γ̈ − mr g x θ = Kmγ Vγ    Mr = M/J₀, mr = m/J₀
    L θ̈ + g θ + x γ̈ = 0

It is bilinear in x (the radius sets the slewing inertia and the θ coupling); the state-space
matrices freeze it at a radius x0.

Normalised form (6)-(9): time τ = t/T with T = 2π√(L/g), radius x̄ = x/L (angles stay), ′ = d/dτ:

    x̄″ = V̄x,   φ″ + aφ = x̄″,   γ″ = V̄γ,   θ″ + aθ = −x̄ γ″,   a = g T²/L = 4π².

The paper prints a = 4π²/T² (eq. 12): that is ω² in seconds; in τ it is 4π². The x in (9) must
be x̄ for (9) to follow from (4), and so it is in (16)-(17), which divide by L. The normalised
actions (10)-(11) and their inverses (16)-(17) map to and from motor voltages; y = −x̄γ (13)
turns slewing at a frozen radius into translation, y″ = V̄y = −x̄ V̄γ (14)-(15).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from antiswing.errors import InputError

A_NORMALISED = 4.0 * math.pi ** 2  # eq. (12) in normalised time
N_LINEAR_STATE = 8
STATE_NAMES = ("x", "gamma", "phi", "theta", "x_dot", "gamma_dot", "phi_dot", "theta_dot")


def linear_params(config) -> dict[str, float]:
    """The parameters of (1)-(4) from a crane config: m, M, J0, L, g, Kmx, Kmg."""
    crane = config.crane
    return {"m": crane.load_mass_kg, "M": crane.trolley_mass_kg, "J0": crane.jib_inertia_kgm2,
            "L": crane.cable_length_m, "g": crane.gravity_ms2, "Kmx": crane.motor_gain_x,
            "Kmg": crane.motor_gain_gamma}


def _accelerations(x, phi, theta, vx, vg, params):
    """(ẍ, γ̈, φ̈, θ̈) of eqs. (1)-(4)."""
    m, M, J0, L, g = (params[k] for k in ("m", "M", "J0", "L", "g"))
    xdd = params["Kmx"] * vx - (m / M) * g * phi
    gdd = (params["Kmg"] * vg + (m / J0) * g * x * theta) / (1.0 + (M / J0) * x * x)
    phidd = (xdd - g * phi) / L
    thetadd = -(g * theta + x * gdd) / L
    return xdd, gdd, phidd, thetadd


def linear_rhs(t, state, u, params: dict) -> np.ndarray:
    """d/dt of (x, γ, φ, θ, ẋ, γ̇, φ̇, θ̇) under eqs. (1)-(4); u = (Vx, Vγ) in volts."""
    state = _rows(state)
    _check_inputs(u)
    x, _, phi, theta = state[:4]
    accel = _accelerations(x, phi, theta, u[0], u[1], params)
    return np.concatenate([state[4:8], np.stack(np.broadcast_arrays(*accel))])


def linear_state_space(config, x0: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of eqs. (1)-(4) with the trolley radius frozen at x0 [m] in the coefficients."""
    _check_radius("x0", x0)
    p = linear_params(config)
    m, M, J0, L, g = (p[k] for k in ("m", "M", "J0", "L", "g"))
    slew = 1.0 + (M / J0) * x0 * x0
    A = np.zeros((8, 8))
    B = np.zeros((8, 2))
    A[0:4, 4:8] = np.eye(4)
    A[4, 2] = -(m / M) * g                                # ẍ
    A[5, 3] = (m / J0) * g * x0 / slew                    # γ̈
    A[6, 2] = (A[4, 2] - g) / L                           # φ̈ = (ẍ − gφ)/L
    A[7, 3] = -(g + x0 * A[5, 3]) / L                     # θ̈ = −(gθ + x γ̈)/L
    B[4, 0] = p["Kmx"]
    B[5, 1] = p["Kmg"] / slew
    B[6, 0] = B[4, 0] / L
    B[7, 1] = -x0 * B[5, 1] / L
    return A, B


def normalised_rhs(tau, state, u, params: dict | None = None) -> np.ndarray:
    """d/dτ of (x̄, γ, φ, θ, x̄′, γ′, φ′, θ′) under eqs. (6)-(9); u = (V̄x, V̄γ); params {"a"}."""
    a = A_NORMALISED if params is None else params.get("a", A_NORMALISED)
    state = _rows(state)
    _check_inputs(u)
    x, _, phi, theta = state[:4]
    ux, ug = np.broadcast_arrays(u[0], u[1], x)[:2]
    accel = (ux, ug, ux - a * phi, -x * ug - a * theta)
    return np.concatenate([state[4:8], np.stack(np.broadcast_arrays(*accel))])


def normalised_state_space(x0_norm: float,
                           a: float = A_NORMALISED) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of eqs. (6)-(9) at a frozen normalised radius x̄0 = x0/L."""
    _check_radius("x0_norm", x0_norm)
    A = np.zeros((8, 8))
    B = np.zeros((8, 2))
    A[0:4, 4:8] = np.eye(4)
    A[6, 2] = A[7, 3] = -a
    B[4, 0] = B[6, 0] = 1.0
    B[5, 1] = 1.0
    B[7, 1] = -x0_norm
    return A, B


@dataclasses.dataclass(frozen=True)
class Normalisation:
    """Scales of eqs. (6)-(12): length L, time T; converts states, times and actions."""

    L: float
    T: float

    @classmethod
    def of(cls, config) -> "Normalisation":
        return cls(config.crane.cable_length_m, config.crane.swing_period_s)

    def time(self, t):
        """τ = t/T."""
        return np.asarray(t, dtype=float) / self.T

    def seconds(self, tau):
        return np.asarray(tau, dtype=float) * self.T

    def _scales(self) -> np.ndarray:
        # x̄ = x/L, angles unchanged; a τ-rate is T times the t-rate
        positions = np.array([1.0 / self.L, 1.0, 1.0, 1.0])
        return np.concatenate([positions, positions * self.T])

    def state(self, state):
        """A dimensional state (x, γ, φ, θ, rates; shape (8,) or (8, N)) in normalised units."""
        return _rows(state) * _column(self._scales(), state)

    def dimensional_state(self, state_norm):
        return _rows(state_norm) / _column(self._scales(), state_norm)


def _rows(state) -> np.ndarray:
    state = np.asarray(state, dtype=float)
    if state.shape[0] != N_LINEAR_STATE:
        raise InputError(f"state must have {N_LINEAR_STATE} rows {STATE_NAMES}, "
                         f"got shape {state.shape}")
    return state


def _check_inputs(u) -> None:
    if np.shape(u)[:1] != (2,):
        raise InputError(f"u must hold the 2 inputs (u_x, u_gamma), got shape {np.shape(u)}")


def _check_radius(name: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) \
            or not math.isfinite(value):
        raise InputError(f"{name} must be a finite radius, got {value!r}")


def _column(scales: np.ndarray, like) -> np.ndarray:
    return scales.reshape((N_LINEAR_STATE,) + (1,) * (np.ndim(like) - 1))


def normalised_actions(config, x, phi, theta, u_x, u_gamma):
    """(V̄x, V̄γ) of eqs. (10)-(11) for motor voltages (Vx, Vγ) at radius x [m], swing φ, θ."""
    p, n = linear_params(config), Normalisation.of(config)
    vx = n.T ** 2 / p["L"] * (p["Kmx"] * u_x - p["m"] / p["M"] * p["g"] * phi)
    vg = n.T ** 2 / (1.0 + p["M"] / p["J0"] * x * x) * (p["Kmg"] * u_gamma
                                                        + p["m"] / p["J0"] * p["g"] * x * theta)
    return vx, vg


def motor_voltages(config, x, phi, theta, action_x, action_gamma):
    """(Vx, Vγ) from normalised actions (V̄x, V̄γ): eqs. (16)-(17), the inverse of (10)-(11)."""
    p, n = linear_params(config), Normalisation.of(config)
    vx = (p["L"] / n.T ** 2 * action_x + p["m"] / p["M"] * p["g"] * phi) / p["Kmx"]
    vg = ((1.0 + p["M"] / p["J0"] * x * x) / n.T ** 2 * action_gamma
          - p["m"] / p["J0"] * p["g"] * x * theta) / p["Kmg"]
    return vx, vg


def slew_as_translation(x_norm, gamma):
    """y = −x̄γ of eq. (13): the slewing displacement seen as a translation at a frozen radius."""
    return -np.asarray(x_norm) * gamma


def slew_action_from_translation(action_y, x_norm):
    """V̄γ from the translation-like action V̄y = −x̄ V̄γ of eq. (14); x̄ must not be 0."""
    if np.any(np.asarray(x_norm) == 0.0):
        raise InputError("x_norm must be nonzero: at the slewing axis rotation cannot be "
                         "expressed as the translation y = -x*gamma (eq. 13)")
    return -np.asarray(action_y) / x_norm
