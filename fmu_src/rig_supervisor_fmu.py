"""FMI 2.0 co-simulation slave of the rig_control law ``supervisor``: the stick-slip supervisor.

Only names the law: the mapping of its settings, inputs and outputs onto FMI variables
is :class:`fmi_plumbing.control_law.ControlLawSlave`.  Built into ``rig_supervisor.fmu`` by
``build/build_controllers.py`` (model identifier ``RigSupervisor``).
"""
from fmi_plumbing.workarounds import apply_pythonfmu_workarounds

apply_pythonfmu_workarounds(globals(), locals(), "RigSupervisor")

from fmi_plumbing.control_law import ControlLawSlave  # noqa: E402
from rig_control import LAWS  # noqa: E402


class RigSupervisor(ControlLawSlave):
    """The ``supervisor`` law of rig_control as an FMU."""

    law = LAWS["supervisor"]
    fmu_name = "rig_supervisor.fmu"
