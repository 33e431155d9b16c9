"""drillrig: the project's drilling rig as an SSP of its FMUs.

The rig is drill string + top-drive speed controller + autodriller + set-point tables
(+ the stability advisor, or the stick-slip supervisor): :mod:`drillrig.layout` (components, FMU files, connections),
:mod:`drillrig.scenarios` (the set-point tables), :mod:`drillrig.values` (every
component's parameter values: the string's schema, the tunings of
:mod:`rig_control.tuning`), :mod:`drillrig.ssp` (:func:`write_rig_ssp`). It runs on the
generic co-simulation package :mod:`rigsim`, which knows nothing of the drill string.
"""
from .layout import (CONTROLLERS, FMU_FILES, PARAMETER_SET, SPEED_LOOPS, STEP, SUPERVISED_LAW, T_END,
                     controller_law, engine_hint, rig_connections)
from .scenarios import SCENARIOS, SUPERVISED_SCENARIOS, scenario_tables
from .ssp import write_rig_ssp
from .values import advisor_settings, rig_parameters

__all__ = ["CONTROLLERS", "SCENARIOS", "PARAMETER_SET", "FMU_FILES", "SPEED_LOOPS", "STEP", "T_END",
           "scenario_tables", "rig_parameters", "advisor_settings", "write_rig_ssp", "rig_connections",
           "engine_hint", "controller_law", "SUPERVISED_LAW", "SUPERVISED_SCENARIOS", "scenario_controllers"]


def scenario_controllers(scenario: str) -> tuple[str, ...]:
    """The controllers a scenario runs with (``rescue``: the stiff PI it rescues)."""
    return ("pi",) if scenario in SUPERVISED_SCENARIOS else CONTROLLERS
