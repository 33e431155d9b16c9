"""drillrig: the project's drilling rig as an SSP of its FMUs.

The rig is drill string + top-drive speed controller + autodriller + set-point tables
(+ the stability advisor): :mod:`drillrig.layout` (components, FMU files, connections),
:mod:`drillrig.scenarios` (the set-point tables), :mod:`drillrig.values` (every
component's parameter values: the string's schema, the tunings of
:mod:`rig_control.tuning`), :mod:`drillrig.ssp` (:func:`write_rig_ssp`). It runs on the
generic co-simulation package :mod:`rigsim`, which knows nothing of the drill string.
"""
from .layout import (CONTROLLERS, FMU_FILES, PARAMETER_SET, SPEED_LOOPS, STEP, T_END, engine_hint,
                     rig_connections)
from .scenarios import SCENARIOS, scenario_tables
from .ssp import write_rig_ssp
from .values import advisor_settings, rig_parameters

__all__ = ["CONTROLLERS", "SCENARIOS", "PARAMETER_SET", "FMU_FILES", "SPEED_LOOPS", "STEP", "T_END",
           "scenario_tables", "rig_parameters", "advisor_settings", "write_rig_ssp", "rig_connections",
           "engine_hint"]
