"""Parameter values of every component of a rig variant: the string's schema values, the
controllers' tunings (:mod:`rig_control.tuning`, computed from the same schema) and the
scenario's tables."""
from __future__ import annotations

from .layout import CONTROLLERS, SPEED_LOOPS
from .scenarios import SUPERVISED_SCENARIOS, scenario_tables

__all__ = ["rig_parameters", "advisor_settings"]


def rig_parameters(controller: str, scenario: str = "drill", params=None, omega=None,
                   wob=None, advisor: bool = False, start=None, supervisor: bool = True,
                   rescue=None) -> dict[str, dict]:
    """Parameter values of every component of a rig variant.

    Parameters
    ----------
    controller : {"pi", "soft_speed", "z_torque"}
    scenario : {"drill", "startup", "connection", "rescue"}
        ``rescue``: controller ``pi`` only; the component ``supervisor`` is added and the
        controller is the two-gain PI (``supervised_speed``: pi's gains, soft_speed's in
        soft mode).
    params : DrillStringParams or dict, optional
        The string's parameters (schema overrides); default the schema defaults.
    omega, wob : float, optional
        Set-points [rad/s], [N]; default ``operating.omega`` / ``operating.wob``. The
        string's ``operating`` group is set to them too (its initial state and the
        tunings' steady state are those of the set-points), unless ``start`` is given.
    advisor : bool
        Add the stability advisor (component ``advisor``) between the set-point tables
        (the driller's request) and the rig; scenario ``drill`` only.
    start : (omega, wob), optional
        The operating point the string starts from (its ``operating`` group, and the
        tunings' steady state) when it differs from the request.
    supervisor : bool
        Scenario ``rescue``: the supervisor engages the soft loop (True) or only
        monitors (False: it detects and reports, the stiff PI stays).
    rescue : (omega, wob), optional
        Scenario ``rescue``: the set-point the supervisor moves to after detection
        (:func:`drillrig.rescue.rescue_point` from a severity map); default the request.

    Returns
    -------
    dict
        component -> {variable: value}.
    """
    from drillstring import DrillStringParams
    from rig_control import tuning

    if controller not in CONTROLLERS:
        raise ValueError(f"controller {controller!r}: choose one of {', '.join(CONTROLLERS)}")
    base = dict(params.to_dict() if hasattr(params, "to_dict") else (params or {}))
    # a real well's case ([well], [string]: tables, not schema values) rides along; the
    # string's FMU holds it (build_fmu.py --params), the SSP binds the scalar values only
    case = params.case_tables() if hasattr(params, "case_tables") else {}
    defaults = DrillStringParams({**base, **case})
    omega = float(defaults.operating.omega if omega is None else omega)
    wob = float(defaults.operating.wob if wob is None else wob)
    if advisor and scenario != "drill":
        raise ValueError(f"the advisor runs in the drill scenario only (got {scenario!r}): its requests "
                         "are operating points, the other scenarios also stop and pick up")
    supervised = scenario in SUPERVISED_SCENARIOS
    if supervised and controller != "pi":
        raise ValueError(f"scenario {scenario!r} rescues the stiff PI: controller 'pi' only (got {controller!r})")
    tables, string_overrides, on_bottom = scenario_tables(scenario, omega, wob)
    if defaults.well is not None and defaults.well.bottom > defaults.well.bit_depth:
        string_overrides.pop("hoisting.initial_clearance", None)   # the case's own clearance
    start_omega, start_wob = (omega, wob) if start is None else (float(start[0]), float(start[1]))
    overrides = {**base, "operating.omega": start_omega, "operating.wob": start_wob,
                 "top_drive.mode": "torque", "hoisting.mode": "block_velocity", **string_overrides}
    p = DrillStringParams({**overrides, **case})
    settings = {"pi": tuning.pi_settings, "soft_speed": tuning.soft_speed_settings,
                "z_torque": tuning.z_torque_settings}[controller](p)
    if supervised:
        settings = tuning.supervised_speed_settings(p)
    auto = tuning.autodriller_settings(p, on_bottom=on_bottom)
    if controller in SPEED_LOOPS:
        # the stability analysis (the FMU's margin outputs, the advisor's chart) sees the top
        # drive under this PI loop (stability.top_boundary = 'speed_loop')
        overrides.update({"stability.top_boundary": "speed_loop", "stability.speed_kp": settings["kp"],
                          "stability.speed_ki": settings["ki"]})
        p = DrillStringParams({**overrides, **case})
    string_values = dict(overrides)
    values = {"setpoints": tables, "controller": settings, "autodriller": auto,
              "drillstring": string_values}
    if advisor:
        values["advisor"] = advisor_settings(p)
    if supervised:
        rescue_speed, rescue_wob = (0.0, 0.0) if rescue is None else (float(rescue[0]), float(rescue[1]))
        values["supervisor"] = tuning.supervisor_settings(p, enabled=supervisor, rescue_speed=rescue_speed,
                                                          rescue_wob=rescue_wob)
    return values


def advisor_settings(params) -> dict:
    """The advisor's parameters: the string's schema values as TOML (it computes the chart
    from them), starting at the string's operating point."""
    return {"string_parameters": params.to_toml(), "initial_speed": params.operating.omega,
            "initial_wob": params.operating.wob}
