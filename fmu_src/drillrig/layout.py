"""The rig's layout: its components, their FMU files and the connections of each variant.

Components (instance names used by every variant):

========================  ===============================================================
``setpoints``             ``rig_setpoints.fmu``: speed, WOB and hoist set-point tables
``controller``            ``rig_pi.fmu`` | ``rig_soft_speed.fmu`` | ``rig_z_torque.fmu``
``autodriller``           ``rig_autodriller.fmu``
``drillstring``           ``drillstring.fmu`` with ``top_drive.mode = "torque"`` and
                          ``hoisting.mode = "block_velocity"`` (Integer codes 1, 1)
``advisor``               ``rig_advisor.fmu`` (``--advisor on`` only)
``supervisor``            ``rig_supervisor.fmu`` (scenario ``rescue`` only; the controller is
                          then ``rig_supervised_speed.fmu``, the stiff PI with soft-speed gains
                          for its ``soft_mode``)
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

With the supervisor (scenario ``rescue``) the set-points pass through it and it drives
the top drive's mode::

    setpoints.speed_setpoint        -> supervisor.requested_speed
    setpoints.wob_setpoint          -> supervisor.requested_wob
    drillstring.surface_speed       -> supervisor.surface_speed
    drillstring.surface_torque      -> supervisor.surface_torque
    supervisor.speed_setpoint       -> controller.speed_setpoint
    supervisor.soft_mode            -> controller.soft_mode
    supervisor.wob_setpoint         -> autodriller.wob_setpoint

The drill string's ``omega_top`` and ``hook_load`` inputs are not used in these modes;
the SSV gives them their start values (rigsim refuses unconnected inputs without a
value). One parameter set, named ``rig``. Ecos applies a parameter set only when named:
the SSD's description says ``--parameterSet rig`` (:func:`engine_hint`).
"""
from __future__ import annotations

__all__ = ["CONTROLLERS", "SPEED_LOOPS", "PARAMETER_SET", "FMU_FILES", "STEP", "T_END", "engine_hint",
           "rig_connections", "controller_law", "SUPERVISED_LAW"]

CONTROLLERS = ("pi", "soft_speed", "z_torque")
#: controllers that are a PI on the top-drive speed: the linear analysis models them
#: (z_torque feeds the string torque back: its chart is the imposed-speed one)
SPEED_LOOPS = ("pi", "soft_speed")
PARAMETER_SET = "rig"
#: component or law -> FMU file name
FMU_FILES = {"drillstring": "drillstring.fmu", "pi": "rig_pi.fmu",
             "soft_speed": "rig_soft_speed.fmu", "z_torque": "rig_z_torque.fmu",
             "autodriller": "rig_autodriller.fmu", "setpoints": "rig_setpoints.fmu",
             "advisor": "rig_advisor.fmu", "supervised_speed": "rig_supervised_speed.fmu",
             "supervisor": "rig_supervisor.fmu"}
#: the top drive's law under the supervisor: the stiff PI with soft-speed gains for soft_mode
SUPERVISED_LAW = "supervised_speed"
#: the rig's communication step [s] (run_rig's default) and the default experiment's end [s],
#: written into the SSD for tools that read them (OMSimulator's fixed-step master)
STEP, T_END = 0.01, 60.0


def engine_hint(ssp_name: str) -> str:
    """The sentence the SSD's description ends with: how to run it with the rig's values."""
    return (f"The rig's values are the parameter set '{PARAMETER_SET}', which Ecos applies only when "
            f"asked: ecos simulate --path {ssp_name} --parameterSet {PARAMETER_SET} --stopTime {T_END:g} "
            f"--stepSize {STEP:g}")


def controller_law(controller: str, supervisor: bool = False) -> str:
    """The law of the ``controller`` component: ``controller``, or under the supervisor the
    two-gain PI (:data:`SUPERVISED_LAW`) whose stiff gains are ``controller``'s."""
    return SUPERVISED_LAW if supervisor else controller


def rig_connections(controller: str, advisor: bool = False, supervisor: bool = False) -> list[tuple[str, str]]:
    """The (start, end) connections of a rig variant.

    With the ``advisor`` (or the ``supervisor``) the set-points pass through it: the
    driller's request (the set-point tables) -> ``advisor.requested_*`` ->
    ``advisor.*_setpoint`` -> the speed controller and the autodriller. The supervisor
    also reads the surface torque and speed and sets the controller's ``soft_mode``.
    """
    if advisor and supervisor:
        raise ValueError("a rig has the advisor or the supervisor, not both")
    relay = "advisor" if advisor else "supervisor" if supervisor else None
    speed_source = f"{relay}.speed_setpoint" if relay else "setpoints.speed_setpoint"
    wob_source = f"{relay}.wob_setpoint" if relay else "setpoints.wob_setpoint"
    conns = [("setpoints.speed_setpoint", f"{relay}.requested_speed"),
             ("setpoints.wob_setpoint", f"{relay}.requested_wob")] if relay else []
    if supervisor:
        conns += [("drillstring.surface_speed", "supervisor.surface_speed"),
                  ("drillstring.surface_torque", "supervisor.surface_torque"),
                  ("supervisor.soft_mode", "controller.soft_mode")]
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
