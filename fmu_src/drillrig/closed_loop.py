"""Each top-drive controller against the string's linear model: reflection and first-mode damping.

Why soft_speed's tuning works, from the project's own linear model (:mod:`drillstring.linear`,
the delay equations z' = A z + B y(t - tau) at the operating point, top drive in torque
mode) with the controller as a linear feedback (continuous time; the 10 ms sampling is
left out):

* the top drive seen from the string is the impedance Z_td(w): a PI on the speed is
  J_td s + k_p + k_i / s; Z-Torque's inner PI C(s) = k_p + k_i / s with the band-passed
  torque feedback G(s) = s tau_hp / ((1 + s tau_lp)(1 + s tau_hp)) over Z is
  (J_td s + C) / (1 + C G / Z). A torsional wave from the pipe (impedance Z) is reflected
  with r = (Z_td - Z) / (Z_td + Z) (:func:`reflection`);
* the closed loop: the state of the string, augmented with the controller's
  (:func:`closed_loop_matrices`: the motor torque enters the top angle's row, the string
  torque at the top is T_m - J_td theta''), and the roots of the delay equation near the
  first torsional mode (:func:`first_mode_roots`: the eigenvalues of the delay-free
  system, each followed to the root of det(s I - A - B e^{-s tau}) = 0).

What it shows (defaults: Z = 302.4 N.m.s/rad, J_td = 2900 kg.m2 against about 200 kg.m2
of string, w1 = 2.50 rad/s): with k_i = w_s^2 J_td the tuned top drive is itself an
oscillator at w_s = w1 and the string's first mode splits into two roots near w1; their
damping grows with k_p until the pair separates (one root heavily damped, the other
back at the string's mode with the top nearly held). The weaker root's damping ratio is
0.0078 at k_p = Z, 0.072 at 10 Z (the tuning), 0.024 at 30 Z; the stiff PI leaves the
first mode at 0.0004 (``tests/test_closed_loop.py``; ``python -m drillrig report``).
The reflection coefficient at w1 alone does not say it: 0.82 at 10 Z.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ControllerModel", "controller_model", "top_impedance", "reflection", "closed_loop_matrices",
           "first_mode_roots", "damping_ratio", "weakest_first_mode"]


@dataclass(frozen=True)
class ControllerModel:
    """A linear controller x' = Ac x + Bc u, T_m = Cc x + Dc u with u = [top speed, string
    torque at the top] (deviations from steady drilling), T_m the motor torque deviation."""

    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Dc: np.ndarray


def controller_model(law: str, settings: dict) -> ControllerModel:
    """The linear model of a top-drive law (``pi``, ``soft_speed``, ``supervised_speed`` in
    stiff mode, ``z_torque``) with its settings (ValueError naming the law otherwise)."""
    kp, ki = settings["kp"], settings["ki"]
    if law in ("pi", "soft_speed", "supervised_speed"):
        # I' = -w, T_m = -kp w + ki I
        return ControllerModel(np.zeros((1, 1)), np.array([[-1.0, 0.0]]), np.array([[ki]]),
                               np.array([[-kp, 0.0]]))
    if law == "z_torque":
        tl, th, z = settings["lowpass_time"], settings["highpass_time"], settings["impedance"]
        if not tl > 0.0:
            raise ValueError(f"z_torque.lowpass_time = {tl!r} s: the linear model needs a low-pass > 0 s")
        # states [I, T_f, T_bar]; w_ref = -(T_f - T_bar) / Z; I' = w_ref - w; T_m = kp (w_ref - w) + ki I
        ref = np.array([0.0, -1.0 / z, 1.0 / z])
        Ac = np.array([ref, [0.0, -1.0 / tl, 0.0], [0.0, 1.0 / th, -1.0 / th]])
        Bc = np.array([[-1.0, 0.0], [0.0, 1.0 / tl], [0.0, 0.0]])
        Cc = (kp * ref + np.array([ki, 0.0, 0.0]))[None, :]
        return ControllerModel(Ac, Bc, Cc, np.array([[-kp, 0.0]]))
    raise ValueError(f"law {law!r}: no linear model; allowed: pi, soft_speed, supervised_speed, z_torque")


def top_impedance(law: str, settings: dict, inertia: float, omega: float) -> complex:
    """Z_td(i omega) (N.m.s/rad) of the top drive under the law, seen from the string."""
    s = 1j * omega
    c = settings["kp"] + settings["ki"] / s
    if law == "z_torque":
        tl, th = settings["lowpass_time"], settings["highpass_time"]
        g = s * th / ((1.0 + s * tl) * (1.0 + s * th))
        return (inertia * s + c) / (1.0 + c * g / settings["impedance"])
    return inertia * s + c


def reflection(law: str, settings: dict, inertia: float, impedance: float, omega: float) -> complex:
    """Reflection coefficient r = (Z_td - Z) / (Z_td + Z) of a torsional wave at the top."""
    ztd = top_impedance(law, settings, inertia, omega)
    return (ztd - impedance) / (ztd + impedance)


def _open_loop(params):
    """The linear model with the top drive in torque mode, its motor torque held; the input
    column of the motor torque; the index of theta in y."""
    from drillstring.linear import linear_model

    base = {"top_drive.mode": "torque", "stability.top_boundary": "speed"}
    model = linear_model(params.replace(**base))
    n = model.B.shape[1]
    it = model.names.index("theta")
    # the motor torque acts on theta's row exactly as a unit damper's -theta' does (linear.py)
    unit = linear_model(params.replace(**{**base, "stability.top_boundary": "speed_loop",
                                          "stability.speed_kp": 1.0, "stability.speed_ki": 1e-300}))
    b = -(unit.A - model.A)[:, n + it]
    return model, b, it


def closed_loop_matrices(params, ctrl: ControllerModel) -> tuple[np.ndarray, np.ndarray, float]:
    """(A, B, tau) of the string with the controller: z' = A z + B z[:n](t - tau), z = [string, controller]."""
    model, b, it = _open_loop(params)
    if ctrl.Dc[0, 1] != 0.0:
        raise ValueError("a controller with the string torque fed straight through has an algebraic loop")
    n, m, k = model.B.shape[1], model.A.shape[0], ctrl.Ac.shape[0]
    J = params["top_drive.inertia"]
    row = n + it                                               # theta''
    speed = np.zeros(m)
    speed[row] = 1.0                                           # theta' is z[n + it]
    # T_m = Cc x + Dc0 theta';  T_top = (1 - J b_theta) T_m - J A_theta z - J B_theta y(t - tau)
    tm_z, tm_x = ctrl.Dc[0, 0] * speed, ctrl.Cc[0]
    A = np.zeros((m + k, m + k))
    A[:m, :m] = model.A + np.outer(b, tm_z)
    A[:m, m:] = np.outer(b, tm_x)
    top_z = (1.0 - J * b[row]) * tm_z - J * model.A[row]
    top_x = (1.0 - J * b[row]) * tm_x
    A[m:, :m] = np.outer(ctrl.Bc[:, 0], speed) + np.outer(ctrl.Bc[:, 1], top_z)
    A[m:, m:] = ctrl.Ac + np.outer(ctrl.Bc[:, 1], top_x)
    B = np.zeros((m + k, n))
    B[:m] = model.B
    B[m:] = -J * np.outer(ctrl.Bc[:, 1], model.B[row])
    return A, B, model.tau


def first_mode_roots(A: np.ndarray, B: np.ndarray, tau: float, w1: float, iterations: int = 200) -> list[complex]:
    """Roots of det(s I - A - B e^{-s tau}) = 0 with frequencies between 0.5 w1 and 2 w1:
    each eigenvalue of the delay-free A + B followed by the fixed point s <- the eigenvalue
    of A + B e^{-s tau} nearest s."""
    n = B.shape[1]

    def matrix(s):
        full = A.astype(complex)
        full[:, :n] += B * np.exp(-s * tau)
        return full

    roots = []
    for s in np.linalg.eigvals(matrix(0.0)):
        if not 0.5 * w1 < s.imag < 2.0 * w1:
            continue
        for _ in range(iterations):
            ev = np.linalg.eigvals(matrix(s))
            new = ev[np.argmin(abs(ev - s))]
            if abs(new - s) < 1e-13 * max(1.0, abs(s)):
                break
            s = new
        roots.append(complex(s))
    return sorted(roots, key=lambda s: s.imag)


def damping_ratio(s: complex) -> float:
    return -s.real / abs(s)


def weakest_first_mode(params, law: str, settings: dict) -> tuple[complex, list[complex]]:
    """The least damped root near the first torsional mode, and all those roots."""
    from rig_control.tuning import stick_slip_frequency

    A, B, tau = closed_loop_matrices(params, controller_model(law, settings))
    roots = first_mode_roots(A, B, tau, stick_slip_frequency(params))
    if not roots:
        raise ValueError(f"{law}: no closed-loop root near the first torsional mode")
    return min(roots, key=damping_ratio), roots
