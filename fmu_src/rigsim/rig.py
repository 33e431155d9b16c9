"""The drilling rig as an SSP: drill string + top-drive speed controller + autodriller + set-points.

Components (instance names used by every variant):

========================  ===============================================================
``setpoints``             ``rig_setpoints.fmu``: speed, WOB and hoist set-point tables
``controller``            ``rig_pi.fmu`` | ``rig_soft_speed.fmu`` | ``rig_z_torque.fmu``
``autodriller``           ``rig_autodriller.fmu``
``drillstring``           ``drillstring.fmu`` with ``top_drive.mode = "torque"`` and
                          ``hoisting.mode = "block_velocity"`` (Integer codes 1, 1)
========================  ===============================================================

Connections::

    setpoints.speed_setpoint        -> controller.speed_setpoint
    drillstring.surface_speed       -> controller.surface_speed
    drillstring.surface_torque      -> controller.surface_torque      (z_torque only)
    controller.top_drive_torque     -> drillstring.top_drive_torque
    setpoints.wob_setpoint          -> autodriller.wob_setpoint
    setpoints.hoist_velocity        -> autodriller.hoist_velocity
    drillstring.measured_hook_load  -> autodriller.measured_hook_load
    autodriller.block_velocity      -> drillstring.block_velocity

The drill string's ``omega_top`` and ``hook_load`` inputs are not used in these modes;
the SSV gives them their start values (rigsim refuses unconnected inputs without a
value). The controllers' settings come from :mod:`rig_control.tuning` (computed from the
same schema parameters as the string), the scenario's set-point tables are the Real
breakpoints of ``setpoints`` (``speed_table_points``, ``speed_table_t1``, ``speed_table_v1``,
...: :meth:`rig_control.setpoints.SetpointSource.fmi_values`), the string's mode switches
Integer codes (``top_drive.mode = 1``: torque). One parameter set, named ``rig``.

Portable: every value bound is Real, Integer or Boolean (the advisor's
``string_parameters``, a TOML text, is the one exception: rigs with the advisor are
written with ``portable=False``), and the SSD carries OMSimulator's fixed-step annotation
(:data:`STEP`). Ecos applies a parameter set only when named: the SSD's description says
``--parameterSet rig``.
"""
from __future__ import annotations

from pathlib import Path

from .ssp_writer import SspWriter

__all__ = ["CONTROLLERS", "SCENARIOS", "PARAMETER_SET", "FMU_FILES", "STEP", "T_END", "scenario_tables",
           "rig_parameters", "write_rig_ssp", "rig_connections", "engine_hint"]

CONTROLLERS = ("pi", "soft_speed", "z_torque")
#: controllers that are a PI on the top-drive speed: the linear analysis models them
#: (z_torque feeds the string torque back: its chart is the imposed-speed one)
SPEED_LOOPS = ("pi", "soft_speed")
SCENARIOS = ("drill", "startup", "connection")
PARAMETER_SET = "rig"
#: component or law -> FMU file name
FMU_FILES = {"drillstring": "drillstring.fmu", "pi": "rig_pi.fmu",
             "soft_speed": "rig_soft_speed.fmu", "z_torque": "rig_z_torque.fmu",
             "autodriller": "rig_autodriller.fmu", "setpoints": "rig_setpoints.fmu",
             "advisor": "rig_advisor.fmu"}
#: startup: the bit starts this far off bottom [m]
STARTUP_CLEARANCE = 0.05
#: connection: pick-up speed [m/s] (negative: up) and duration [s]
PICKUP_VELOCITY, PICKUP_TIME = -0.05, 2.0
#: the rig's communication step [s] (run_rig's default) and the default experiment's end [s],
#: written into the SSD for tools that read them (OMSimulator's fixed-step master)
STEP, T_END = 0.01, 60.0


def engine_hint(ssp_name: str) -> str:
    """The sentence the SSD's description ends with: how to run it with the rig's values."""
    return (f"The rig's values are the parameter set '{PARAMETER_SET}', which Ecos applies only when "
            f"asked: ecos simulate --path {ssp_name} --parameterSet {PARAMETER_SET} --stopTime {T_END:g} "
            f"--stepSize {STEP:g}")


def _table(points) -> str:
    return "; ".join(f"{t!r} {v!r}" for t, v in points)


def scenario_tables(scenario: str, omega: float, wob: float) -> tuple[dict, dict, bool]:
    """Set-point tables, drill-string overrides and whether the autodriller starts on bottom.

    - ``drill``: on bottom from t = 0 at (omega, wob);
    - ``startup``: off bottom by :data:`STARTUP_CLEARANCE`; rotation ramps up over
      0-10 s; at 12 s the autodriller takes over (block down at its ROP limit, tags
      bottom, holds the WOB);
    - ``connection``: drill to 30 s; pick up off bottom (manual hoist) 30-32 s; rotation
      down 33-38 s, held at rest to 42 s, up again 42-47 s; automatic WOB from 48 s.

    Returns
    -------
    tables : dict
        ``speed_table``, ``wob_table``, ``hoist_table`` strings.
    drillstring : dict
        Schema overrides of the drill string (``hoisting.initial_clearance``).
    on_bottom : bool
    """
    w, W = float(omega), float(wob)
    if scenario == "drill":
        return ({"speed_table": _table([(0.0, w)]), "wob_table": _table([(0.0, W)]),
                 "hoist_table": _table([(0.0, 0.0)])}, {}, True)
    if scenario == "startup":
        return ({"speed_table": _table([(0.0, 0.0), (10.0, w)]),
                 "wob_table": _table([(0.0, 0.0), (12.0, 0.0), (12.0, W)]),
                 "hoist_table": _table([(0.0, 0.0)])},
                {"hoisting.initial_clearance": STARTUP_CLEARANCE}, False)
    if scenario == "connection":
        t_up = 30.0 + PICKUP_TIME
        return ({"speed_table": _table([(0.0, w), (33.0, w), (38.0, 0.0), (42.0, 0.0), (47.0, w)]),
                 "wob_table": _table([(0.0, W), (30.0, W), (30.0, 0.0), (48.0, 0.0), (48.0, W)]),
                 "hoist_table": _table([(0.0, 0.0), (30.0, 0.0), (30.0, PICKUP_VELOCITY),
                                        (t_up, PICKUP_VELOCITY), (t_up, 0.0)])}, {}, True)
    raise ValueError(f"scenario {scenario!r}: choose one of {', '.join(SCENARIOS)}")


def rig_connections(controller: str, advisor: bool = False) -> list[tuple[str, str]]:
    """The (start, end) connections of a rig variant.

    With the ``advisor`` the set-points pass through it: the driller's request (the
    set-point tables) -> ``advisor.requested_*`` -> ``advisor.*_setpoint`` -> the
    speed controller and the autodriller.
    """
    speed_source = "advisor.speed_setpoint" if advisor else "setpoints.speed_setpoint"
    wob_source = "advisor.wob_setpoint" if advisor else "setpoints.wob_setpoint"
    conns = [("setpoints.speed_setpoint", "advisor.requested_speed"),
             ("setpoints.wob_setpoint", "advisor.requested_wob")] if advisor else []
    conns += [(speed_source, "controller.speed_setpoint"),
              ("drillstring.surface_speed", "controller.surface_speed")]
    if controller == "z_torque":
        conns.append(("drillstring.surface_torque", "controller.surface_torque"))
    conns += [("controller.top_drive_torque", "drillstring.top_drive_torque"),
              (wob_source, "autodriller.wob_setpoint"),
              ("setpoints.hoist_velocity", "autodriller.hoist_velocity"),
              ("drillstring.measured_hook_load", "autodriller.measured_hook_load"),
              ("autodriller.block_velocity", "drillstring.block_velocity")]
    return conns


def rig_parameters(controller: str, scenario: str = "drill", params=None, omega=None,
                   wob=None, advisor: bool = False, start=None) -> dict[str, dict]:
    """Parameter values of every component of a rig variant.

    Parameters
    ----------
    controller : {"pi", "soft_speed", "z_torque"}
    scenario : {"drill", "startup", "connection"}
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
    defaults = DrillStringParams(base)
    omega = float(defaults.operating.omega if omega is None else omega)
    wob = float(defaults.operating.wob if wob is None else wob)
    if advisor and scenario != "drill":
        raise ValueError(f"the advisor runs in the drill scenario only (got {scenario!r}): its requests "
                         "are operating points, the other scenarios also stop and pick up")
    tables, string_overrides, on_bottom = scenario_tables(scenario, omega, wob)
    start_omega, start_wob = (omega, wob) if start is None else (float(start[0]), float(start[1]))
    overrides = {**base, "operating.omega": start_omega, "operating.wob": start_wob,
                 "top_drive.mode": "torque", "hoisting.mode": "block_velocity", **string_overrides}
    p = DrillStringParams(overrides)
    settings = {"pi": tuning.pi_settings, "soft_speed": tuning.soft_speed_settings,
                "z_torque": tuning.z_torque_settings}[controller](p)
    auto = tuning.autodriller_settings(p, on_bottom=on_bottom)
    if controller in SPEED_LOOPS:
        # the stability analysis (the FMU's margin outputs, the advisor's chart) sees the top
        # drive under this PI loop (stability.top_boundary = 'speed_loop')
        overrides.update({"stability.top_boundary": "speed_loop", "stability.speed_kp": settings["kp"],
                          "stability.speed_ki": settings["ki"]})
        p = DrillStringParams(overrides)
    string_values = dict(overrides)
    values = {"setpoints": tables, "controller": settings, "autodriller": auto,
              "drillstring": string_values}
    if advisor:
        values["advisor"] = advisor_settings(p)
    return values


def advisor_settings(params) -> dict:
    """The advisor's parameters: the string's schema values as TOML (it computes the chart
    from them), starting at the string's operating point."""
    return {"string_parameters": params.to_toml(), "initial_speed": params.operating.omega,
            "initial_wob": params.operating.wob}


def _input_starts(fmu_path, names) -> dict:
    from fmpy import read_model_description
    md = read_model_description(str(fmu_path), validate=False)
    return {v.name: float(v.start) for v in md.modelVariables if v.name in names and v.start is not None}


def write_rig_ssp(dest, controller: str, fmu_dir, scenario: str = "drill", params=None,
                  omega=None, wob=None, advisor: bool = False, start=None) -> Path:
    """Write one rig variant as an SSP.

    Parameters
    ----------
    dest : path
        The ``.ssp`` to write.
    fmu_dir : path or dict
        Folder with the FMUs named as in :data:`FMU_FILES`, or a dict law/component ->
        FMU path.
    """
    from rig_control import LAWS

    fmus = ({k: Path(fmu_dir) / v for k, v in FMU_FILES.items()} if not isinstance(fmu_dir, dict)
            else {k: Path(v) for k, v in fmu_dir.items()})
    values = rig_parameters(controller, scenario, params, omega, wob, advisor=advisor, start=start)
    w = SspWriter(f"rig_{controller}_{scenario}", parameter_set=PARAMETER_SET,
                  description=f"drill string + {controller} speed controller + autodriller + "
                              f"set-points, scenario {scenario}. {engine_hint(Path(dest).name)}",
                  step_size=STEP, portable=not advisor)
    w.default_experiment = (0.0, T_END)
    # each law's settings as its FMU takes them (the set-point tables: Real breakpoints)
    w.add_component("setpoints", fmus["setpoints"], LAWS["setpoints"].fmi_values(values["setpoints"]))
    if advisor:
        w.add_component("advisor", fmus["advisor"], values["advisor"])
    w.add_component("controller", fmus[controller], LAWS[controller].fmi_values(values["controller"]))
    w.add_component("autodriller", fmus["autodriller"], LAWS["autodriller"].fmi_values(values["autodriller"]))
    string_values = dict(values["drillstring"])
    string_values.update(_input_starts(fmus["drillstring"], ("omega_top", "hook_load")))
    w.add_component("drillstring", fmus["drillstring"], string_values)
    for a, b in rig_connections(controller, advisor):
        w.connect(a, b)
    return w.write(dest)
