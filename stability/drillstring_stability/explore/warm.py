"""Loaded by the explorer's fork server (:mod:`.child`): drillstring's kernels and a short
simulation, so every child forked from it starts with the compiled code in memory."""
from drillstring import DrillStringParams
from drillstring.simulator import simulate

import drillstring_stability.chart  # noqa: F401  (the linear analysis, for the report)

simulate(DrillStringParams(), 0.05)
