"""Fixed-step integration of the plant: RK4 sub-steps inside each 10 ms control step.

Friction is integrated without chatter by Karnopp's stick-slip switching: each drive is either
slipping in a known direction (smooth friction, ordinary RK4) or stuck (its acceleration held at
zero as a constraint on the coupled equations). At the start of every sub-step a drive that is
stuck, inside the zero-velocity band, or whose velocity just crossed zero is tested: the friction
needed to hold it is computed from the constrained equations and compared with the breakaway
level. The mode is frozen during a sub-step, so RK4 only ever sees smooth right-hand sides.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from antiswing.sim import layout as ix
from antiswing.sim.model import rigid_body, solve4
from antiswing.sim.terms_kernel import ACC_ITERATIONS, STACK, add_terms

_DRIVE_AXES = (0, 1)  # generalized coordinates with a drive and friction: x, gamma


@njit(cache=True, inline="always")
def _scale(p, axis):
    """Generalized force per volt on a drive: M·Kmx for the trolley, J₀·Kmγ for the jib."""
    if axis == 0:
        return p[ix.M_TROLLEY] * p[ix.KMX]
    return p[ix.J0] * p[ix.KMG]


@njit(cache=True, inline="always")
def _block(axis):
    return ix.FRIC_X if axis == 0 else ix.FRIC_G


@njit(cache=True, inline="always")
def _bump(p, block, position):
    if p[block + ix.F_BUMP] == 0.0:
        return 0.0  # skip the exponential: this runs four times per RK4 stage
    width = p[block + ix.F_BUMP_W]
    offset = (position - p[block + ix.F_BUMP_AT]) / width
    return p[block + ix.F_BUMP] * math.exp(-offset * offset)


@njit(cache=True, inline="always")
def has_static_friction(p, axis):
    """True when the drive has any friction level at zero speed, so it can stick."""
    if _servo_tau(p, axis) > 0.0:
        return False  # a velocity servo's inner loop drives through its friction
    k = _block(axis)
    return (p[k + ix.F_CP] + p[k + ix.F_CN] + p[k + ix.F_SP] + p[k + ix.F_SN]
            + p[k + ix.F_STRIBECK] + abs(p[k + ix.F_BUMP])) > 0.0


@njit(cache=True, inline="always")
def _servo_tau(p, axis):
    return p[ix.SERVO_TAU_X] if axis == 0 else p[ix.SERVO_TAU_G]


@njit(cache=True, inline="always")
def _drive_terms(s, vx, vg, p, rhs):
    """The drive types other than a plain force drive: an H-bridge's back-EMF while it drives
    (it coasts at zero command), and a velocity servo's prescribed acceleration
    (gain·u − rate)/tau, which _solve_constrained imposes on its axis's row."""
    for axis in _DRIVE_AXES:
        v = vx if axis == 0 else vg
        rate = s[ix.XD + axis]
        emf = p[ix.EMF_X + axis]
        if emf > 0.0 and abs(v) > p[ix.COAST_BELOW_X + axis]:
            rhs[axis] -= _scale(p, axis) * emf * rate
        tau = _servo_tau(p, axis)
        if tau > 0.0:
            rhs[axis] = (p[ix.SERVO_GAIN_X + axis] * v - rate) / tau


@njit(cache=True, inline="always")
def friction_voltage(p, axis, direction, velocity, position):
    """Friction [V] while slipping in `direction` (±1); it points along the motion (eq. 18, signs
    derived so that u = V + Ff makes ẍ = Km·V, eq. 22)."""
    k = _block(axis)
    level = _bump(p, k, position)
    if p[k + ix.F_STRIBECK] != 0.0:
        ratio = velocity / p[k + ix.F_VSTRIBECK]
        level += p[k + ix.F_STRIBECK] * math.exp(-ratio * ratio)
    if direction > 0:
        return p[k + ix.F_CP] + level + p[k + ix.F_BP] * velocity
    return -(p[k + ix.F_CN] + level) + p[k + ix.F_BN] * velocity


@njit(cache=True)
def breakaway_voltage(p, axis, direction, position):
    """Largest friction [V] the drive can hold at rest against a push in `direction`."""
    k = _block(axis)
    if direction > 0:
        level = max(p[k + ix.F_SP], p[k + ix.F_CP] + p[k + ix.F_STRIBECK])
    else:
        level = max(p[k + ix.F_SN], p[k + ix.F_CN] + p[k + ix.F_STRIBECK])
    return level + _bump(p, k, position)


@njit(cache=True, inline="always")
def _command(inputs, p, sub_index, delay_subs, n_sub, axis):
    """Command voltage reaching a drive at a global sub-step index: delayed by a whole number of
    sub-steps (zero before the record starts, the crane was at rest), then clipped."""
    k = (sub_index - delay_subs) // n_sub
    if k < 0:
        return 0.0
    if k >= inputs.shape[0]:
        k = inputs.shape[0] - 1
    limit = p[ix.SAT_X] if axis == 0 else p[ix.SAT_G]
    return min(max(inputs[k, axis], -limit), limit)


@njit(cache=True, inline="always")
def _gear_engaged(s, p, vg):
    """Whether the slewing gear transmits the drive torque: always without backlash; with it,
    only while the motor side rests on a flank of the dead band and pushes into it."""
    gap = p[ix.BACKLASH_G]
    if gap <= 0.0:
        return True
    position = s[ix.GEAR_G]
    return (position >= gap and vg > 0.0) or (position <= -gap and vg < 0.0)


@njit(cache=True, inline="always")
def _assemble(s, vx, vg, L_ddot, p, A, rhs, qdd, stack):
    """Mass matrix and right-hand side (bias + drives + effects + friction of slipping drives
    + user terms, which see the accelerations `qdd` of the last solve)."""
    rigid_body(s[ix.X:ix.L], s[ix.XD:ix.LD], s[ix.L], s[ix.LD], L_ddot, p, A, rhs)
    if p[ix.LAG_X] > 0.0:
        vx = s[ix.VX_APPLIED]
    if p[ix.LAG_G] > 0.0:
        vg = s[ix.VG_APPLIED]
    rhs[0] += _scale(p, 0) * vx
    if _gear_engaged(s, p, vg):
        rhs[1] += _scale(p, 1) * vg
    inertia = p[ix.M_LOAD] * s[ix.L] * s[ix.L]
    phid, thetad = s[ix.PHID], s[ix.THETAD]
    rhs[2] -= inertia * (p[ix.SWING_DAMP_PHI] * phid + p[ix.SWING_DRAG_PHI] * abs(phid) * phid)
    rhs[3] -= inertia * (p[ix.SWING_DAMP_THETA] * thetad
                         + p[ix.SWING_DRAG_THETA] * abs(thetad) * thetad)
    for axis in _DRIVE_AXES:
        mode = s[ix.MODE_X + axis]
        velocity = s[ix.XD + axis]
        if mode == 0.0 and has_static_friction(p, axis):
            continue  # stuck: friction is whatever the constraint needs
        direction = mode
        if not has_static_friction(p, axis):
            direction = 1.0 if velocity >= 0.0 else -1.0
        rhs[axis] -= _scale(p, axis) * friction_voltage(p, axis, direction, velocity,
                                                        s[ix.X + axis])
    if p[ix.TERM_COUNT] > 0.0:  # user terms: one equation each, or a load force in all
        add_terms(s, vx, vg, p, qdd, stack, rhs)
    # last: a velocity servo's row becomes its prescribed acceleration, whatever forces (user
    # terms included) act on that axis: its inner loop rejects them
    _drive_terms(s, vx, vg, p, rhs)


@njit(cache=True, inline="always")
def _solve_constrained(s, p, A, rhs, work_A, work_b, qdd):
    """q̈ with every stuck drive's acceleration held at zero."""
    for i in range(4):  # explicit loops: numba's slice assignment costs ~100 ns here
        work_b[i] = rhs[i]
        for k in range(4):
            work_A[i, k] = A[i, k]
    for axis in _DRIVE_AXES:
        servo = _servo_tau(p, axis) > 0.0   # its row holds the prescribed acceleration
        if servo or (s[ix.MODE_X + axis] == 0.0 and has_static_friction(p, axis)):
            for k in range(4):
                work_A[axis, k] = 0.0
            work_A[axis, axis] = 1.0
            work_b[axis] = rhs[axis] if servo else 0.0
    solve4(work_A, work_b, qdd)


@njit(cache=True, inline="always")
def _derivative(s, vx, vg, L_ddot, p, A, rhs, work_A, work_b, qdd, stack, out):
    _assemble(s, vx, vg, L_ddot, p, A, rhs, qdd, stack)
    _solve_constrained(s, p, A, rhs, work_A, work_b, qdd)
    if p[ix.TERM_USES_ACC] > 0.0:
        # a term reading accelerations makes the equations implicit: fixed-point passes from
        # the previous solve (the terms are small next to the inertia they perturb)
        for _ in range(ACC_ITERATIONS):
            _assemble(s, vx, vg, L_ddot, p, A, rhs, qdd, stack)
            _solve_constrained(s, p, A, rhs, work_A, work_b, qdd)
    for i in range(4):
        out[ix.X + i] = s[ix.XD + i]
        out[ix.XD + i] = qdd[i]
    out[ix.L] = s[ix.LD]
    out[ix.LD] = L_ddot
    out[ix.VX_APPLIED] = (vx - s[ix.VX_APPLIED]) / p[ix.LAG_X] if p[ix.LAG_X] > 0.0 else 0.0
    out[ix.VG_APPLIED] = (vg - s[ix.VG_APPLIED]) / p[ix.LAG_G] if p[ix.LAG_G] > 0.0 else 0.0
    out[ix.MODE_X] = 0.0
    out[ix.MODE_G] = 0.0
    out[ix.TIME] = 1.0
    _gear_derivative(s, vg, p, qdd, out)


@njit(cache=True, inline="always")
def _gear_derivative(s, vg, p, qdd, out):
    """Motion of the motor side inside the dead band: with the gear engaged it turns with the
    jib; free, the drive torque accelerates its own small inertia only (ratio GEAR_INERTIA_G
    of J₀): γ̈_motor = Kmγ·u / ratio, and the gap coordinate follows γ̈_motor − γ̈."""
    out[ix.GEAR_G] = s[ix.GEAR_GD]
    if p[ix.BACKLASH_G] <= 0.0:
        out[ix.GEAR_GD] = 0.0
        return
    if p[ix.LAG_G] > 0.0:
        vg = s[ix.VG_APPLIED]
    if _gear_engaged(s, p, vg):
        out[ix.GEAR_GD] = 0.0
    else:
        out[ix.GEAR_GD] = p[ix.KMG] * vg / p[ix.GEAR_INERTIA_G] - qdd[1]


@njit(cache=True, inline="always")
def _gear_contact(state, p):
    """After a sub-step: the motor side cannot pass a flank; reaching one it stops against it
    (a plastic impact: its small momentum is absorbed)."""
    gap = p[ix.BACKLASH_G]
    if gap <= 0.0:
        return
    position = state[ix.GEAR_G]
    if position >= gap or position <= -gap:
        side = 1.0 if position > 0.0 else -1.0
        state[ix.GEAR_G] = side * gap
        if state[ix.GEAR_GD] * side > 0.0:
            state[ix.GEAR_GD] = 0.0


@njit(cache=True, inline="always")
def _update_modes(s, vx, vg, L_ddot, p, A, rhs, work_A, work_b, qdd, stack):
    """Karnopp switching at a sub-step boundary (see the module docstring)."""
    for axis in _DRIVE_AXES:
        if not has_static_friction(p, axis):
            continue
        mode_at, vel_at = ix.MODE_X + axis, ix.XD + axis
        mode, velocity = s[mode_at], s[vel_at]
        band = p[_block(axis) + ix.F_DS]
        if mode != 0.0 and velocity * mode > 0.0 and abs(velocity) >= band:
            continue  # slipping steadily: nothing to decide
        # Friction needed to hold this drive, the other in its present mode.
        s[mode_at] = 0.0
        _assemble(s, vx, vg, L_ddot, p, A, rhs, qdd, stack)
        _solve_constrained(s, p, A, rhs, work_A, work_b, qdd)
        needed = -rhs[axis]
        for k in range(4):
            needed += A[axis, k] * qdd[k]
        push = -1.0 if needed > 0.0 else 1.0  # friction opposes the impending motion
        hold = breakaway_voltage(p, axis, push, s[ix.X + axis]) * _scale(p, axis)
        if abs(needed) <= hold:
            s[vel_at] = 0.0  # stuck
        else:
            s[mode_at] = push
            if velocity * push < 0.0:
                s[vel_at] = 0.0  # breaking away against a small opposite creep


# nogil: simulate_batch runs it in threads side by side (a numba-parallel batch kernel cost
# over three minutes of compilation on a fresh clone, for a loop over independent runs)
@njit(cache=True, nogil=True)
def run(state, p, inputs, k0, k1, dt, n_sub, out):
    """Advance `state` in place over control steps k0..k1-1 (inputs[k] held during step k) with
    n_sub RK4 sub-steps each; write the state after step k to out[k - k0]."""
    h = dt / n_sub
    delay_x = int(round(p[ix.DELAY_X] / h))
    delay_g = int(round(p[ix.DELAY_G] / h))
    if 0.0 < p[ix.LAG_X] < 0.5 * h or 0.0 < p[ix.LAG_G] < 0.5 * h:
        # A lag shorter than half a sub-step would make RK4 unstable (h/τ > 2.8) and is
        # invisible at the 100 Hz sampling anyway: treat it as no lag.
        p = p.copy()
        for slot in (ix.LAG_X, ix.LAG_G):
            if p[slot] < 0.5 * h:
                p[slot] = 0.0
    A = np.empty((4, 4))
    rhs = np.empty(4)
    work_A = np.empty((4, 4))
    work_b = np.empty(4)
    qdd = np.zeros(4)
    stack = np.empty(STACK)
    k1s = np.empty(ix.N_STATE)
    k2s = np.empty(ix.N_STATE)
    k3s = np.empty(ix.N_STATE)
    k4s = np.empty(ix.N_STATE)
    tmp = np.empty(ix.N_STATE)
    n = ix.N_STATE
    for k in range(k0, k1):
        L_ddot = inputs[k, ix.L_DDOT]
        for j in range(n_sub):
            sub = k * n_sub + j
            vx = _command(inputs, p, sub, delay_x, n_sub, 0)
            vg = _command(inputs, p, sub, delay_g, n_sub, 1)
            _update_modes(state, vx, vg, L_ddot, p, A, rhs, work_A, work_b, qdd, stack)
            _derivative(state, vx, vg, L_ddot, p, A, rhs, work_A, work_b, qdd, stack, k1s)
            for i in range(n):
                tmp[i] = state[i] + 0.5 * h * k1s[i]
            _derivative(tmp, vx, vg, L_ddot, p, A, rhs, work_A, work_b, qdd, stack, k2s)
            for i in range(n):
                tmp[i] = state[i] + 0.5 * h * k2s[i]
            _derivative(tmp, vx, vg, L_ddot, p, A, rhs, work_A, work_b, qdd, stack, k3s)
            for i in range(n):
                tmp[i] = state[i] + h * k3s[i]
            _derivative(tmp, vx, vg, L_ddot, p, A, rhs, work_A, work_b, qdd, stack, k4s)
            for i in range(n):
                state[i] += h / 6.0 * (k1s[i] + 2.0 * k2s[i] + 2.0 * k3s[i] + k4s[i])
            _gear_contact(state, p)
            for axis in _DRIVE_AXES:
                mode = state[ix.MODE_X + axis]
                if mode != 0.0 and state[ix.XD + axis] * mode < 0.0 \
                        and has_static_friction(p, axis):
                    state[ix.XD + axis] = 0.0  # crossed zero: the next boundary decides
        for i in range(n):
            out[k - k0, i] = state[i]


@njit(cache=True)
def derivative(state, vx, vg, L_ddot, p):
    """State derivative at one instant (for solve_ivp comparisons and tests), modes as in state."""
    out = np.empty(ix.N_STATE)
    _derivative(state, vx, vg, L_ddot, p, np.empty((4, 4)), np.empty(4), np.empty((4, 4)),
                np.empty(4), np.zeros(4), np.empty(STACK), out)
    return out
