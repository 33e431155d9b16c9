"""One rig variant written as an SSP (:class:`rigsim.ssp_writer.SspWriter`).

Portable: every value bound is Real, Integer or Boolean (the advisor's
``string_parameters``, a TOML text, is the one exception: rigs with the advisor are
written with ``portable=False``), and the SSD carries OMSimulator's fixed-step annotation
(:data:`drillrig.layout.STEP`). The controllers' settings come from
:mod:`rig_control.tuning`, the scenario's set-point tables are the Real breakpoints of
``setpoints`` (:meth:`rig_control.setpoints.SetpointSource.fmi_values`), the string's
mode switches Integer codes (``top_drive.mode = 1``: torque).
"""
from __future__ import annotations

from pathlib import Path

from rigsim.ssp_writer import SspWriter

from .layout import FMU_FILES, PARAMETER_SET, STEP, T_END, controller_law, engine_hint, rig_connections
from .scenarios import SUPERVISED_SCENARIOS
from .values import rig_parameters

__all__ = ["write_rig_ssp"]


def _input_starts(fmu_path, names) -> dict:
    from fmpy import read_model_description
    md = read_model_description(str(fmu_path), validate=False)
    return {v.name: float(v.start) for v in md.modelVariables if v.name in names and v.start is not None}


def write_rig_ssp(dest, controller: str, fmu_dir, scenario: str = "drill", params=None,
                  omega=None, wob=None, advisor: bool = False, start=None, supervisor: bool = True,
                  rescue=None) -> Path:
    """Write one rig variant as an SSP.

    Parameters
    ----------
    dest : path
        The ``.ssp`` to write.
    fmu_dir : path or dict
        Folder with the FMUs named as in :data:`drillrig.layout.FMU_FILES`, or a dict
        law/component -> FMU path.
    supervisor, rescue
        Scenario ``rescue``: see :func:`drillrig.values.rig_parameters`.
    """
    from rig_control import LAWS

    fmus = ({k: Path(fmu_dir) / v for k, v in FMU_FILES.items()} if not isinstance(fmu_dir, dict)
            else {k: Path(v) for k, v in fmu_dir.items()})
    values = rig_parameters(controller, scenario, params, omega, wob, advisor=advisor, start=start,
                            supervisor=supervisor, rescue=rescue)
    supervised = scenario in SUPERVISED_SCENARIOS
    law = controller_law(controller, supervised)
    w = SspWriter(f"rig_{controller}_{scenario}", parameter_set=PARAMETER_SET,
                  description=f"drill string + {controller} speed controller + autodriller + "
                              f"{'stick-slip supervisor + ' if supervised else ''}"
                              f"set-points, scenario {scenario}. {engine_hint(Path(dest).name)}",
                  step_size=STEP, portable=not advisor)
    w.default_experiment = (0.0, T_END)
    # each law's settings as its FMU takes them (the set-point tables: Real breakpoints)
    w.add_component("setpoints", fmus["setpoints"], LAWS["setpoints"].fmi_values(values["setpoints"]))
    if advisor:
        w.add_component("advisor", fmus["advisor"], values["advisor"])
    if supervised:
        w.add_component("supervisor", fmus["supervisor"], LAWS["supervisor"].fmi_values(values["supervisor"]))
    w.add_component("controller", fmus[law], LAWS[law].fmi_values(values["controller"]))
    w.add_component("autodriller", fmus["autodriller"], LAWS["autodriller"].fmi_values(values["autodriller"]))
    string_values = dict(values["drillstring"])
    string_values.update(_input_starts(fmus["drillstring"], ("omega_top", "hook_load")))
    w.add_component("drillstring", fmus["drillstring"], string_values)
    for a, b in rig_connections(controller, advisor, supervised):
        w.connect(a, b)
    return w.write(dest)
