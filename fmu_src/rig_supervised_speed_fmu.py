"""FMI 2.0 co-simulation slave of the rig_control law ``supervised_speed``: the two-gain top-drive PI.

Only names the law: the mapping of its settings, inputs and outputs onto FMI variables
is :class:`fmi_plumbing.control_law.ControlLawSlave`.  Built into ``rig_supervised_speed.fmu`` by
``build/build_controllers.py`` (model identifier ``RigSupervisedSpeed``).
"""
from fmi_plumbing.workarounds import apply_pythonfmu_workarounds

apply_pythonfmu_workarounds(globals(), locals(), "RigSupervisedSpeed")

from fmi_plumbing.control_law import ControlLawSlave  # noqa: E402
from rig_control import LAWS  # noqa: E402


class RigSupervisedSpeed(ControlLawSlave):
    """The ``supervised_speed`` law of rig_control as an FMU."""

    law = LAWS["supervised_speed"]
    fmu_name = "rig_supervised_speed.fmu"
