"""The controllers' report: reflection at w1 and closed-loop damping of the first mode.

``python -m drillrig report [--params FILE]`` prints, at the string's operating point,
for each top-drive tuning of :mod:`rig_control.tuning` (and soft_speed's k_p swept over
multiples of Z) the reflection coefficient |r| at w1 and the first-mode roots of the
closed loop (:mod:`drillrig.closed_loop`).
"""
from __future__ import annotations

__all__ = ["controller_rows", "kp_sweep_rows", "format_report", "KP_FACTORS"]

#: soft_speed's k_p / Z in the sweep
KP_FACTORS = (1.0, 3.0, 10.0, 30.0, 100.0)


def _row(params, name: str, law: str, settings: dict) -> dict:
    from rig_control.tuning import pipe_impedance, stick_slip_frequency

    from .closed_loop import damping_ratio, reflection, weakest_first_mode

    w1 = stick_slip_frequency(params)
    weak, roots = weakest_first_mode(params, law, settings)
    r = reflection(law, settings, params["top_drive.inertia"], pipe_impedance(params), w1)
    return {"name": name, "law": law, "kp": settings["kp"], "ki": settings["ki"], "reflection": abs(r),
            "damping": damping_ratio(weak), "roots": [(s.imag, damping_ratio(s)) for s in roots]}


def controller_rows(params) -> list[dict]:
    """One row per tuned controller (pi, soft_speed, z_torque)."""
    from rig_control import tuning

    return [_row(params, name, name, getattr(tuning, f"{name}_settings")(params))
            for name in ("pi", "soft_speed", "z_torque")]


def kp_sweep_rows(params, factors=KP_FACTORS) -> list[dict]:
    """soft_speed with k_p = c Z (k_i = w_s^2 J_td) for each c of ``factors``."""
    from rig_control import tuning

    return [_row(params, f"kp = {c:g} Z", "soft_speed", tuning.soft_speed_settings(params, c)) for c in factors]


def format_report(params) -> str:
    from rig_control.tuning import pipe_impedance, stick_slip_frequency

    head = (f"operating point {params.operating.omega:g} rad/s, {params.operating.wob:g} N; "
            f"Z = {pipe_impedance(params):.2f} N.m.s/rad, w1 = {stick_slip_frequency(params):.4f} rad/s, "
            f"J_td = {params['top_drive.inertia']:g} kg.m2")
    lines = [head, "", f"{'controller':14s} {'kp N.m.s/rad':>13s} {'ki N.m/rad':>11s} {'|r(w1)|':>8s} "
             f"{'zeta (weakest)':>14s}  first-mode roots (rad/s: zeta)"]
    for group in (controller_rows(params), kp_sweep_rows(params)):
        for r in group:
            roots = ", ".join(f"{w:.3f}: {z:.4f}" for w, z in r["roots"])
            lines.append(f"{r['name']:14s} {r['kp']:13.1f} {r['ki']:11.1f} {r['reflection']:8.3f} "
                         f"{r['damping']:14.5f}  {roots}")
        lines.append("")
    return "\n".join(lines)
