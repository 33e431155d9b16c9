"""The rig's scenarios as set-point tables (the ``setpoints`` component's strings)."""
from __future__ import annotations

__all__ = ["SCENARIOS", "SUPERVISED_SCENARIOS", "STARTUP_CLEARANCE", "OFF_BOTTOM_CLEARANCE", "SPIN_UP_TIME",
           "PICKUP_VELOCITY", "PICKUP_TIME", "scenario_tables"]

SCENARIOS = ("drill", "startup", "connection", "rescue", "off_bottom")
#: scenarios with the stick-slip supervisor (and the two-gain top drive)
SUPERVISED_SCENARIOS = ("rescue",)
#: startup: the bit starts this far off bottom [m]
STARTUP_CLEARANCE = 0.05
#: off_bottom: the bit's clearance [m] when the string's case has none (the paper's string,
#: or a case on bottom); a case off bottom keeps its own (hole_depth - bit_depth)
OFF_BOTTOM_CLEARANCE = 1.0
#: off_bottom: the surface speed set-point ramps from rest to the request over this [s]
SPIN_UP_TIME = 5.0
#: connection: pick-up speed [m/s] (negative: up) and duration [s]
PICKUP_VELOCITY, PICKUP_TIME = -0.05, 2.0


def _table(points) -> str:
    return "; ".join(f"{t!r} {v!r}" for t, v in points)


def scenario_tables(scenario: str, omega: float, wob: float) -> tuple[dict, dict, bool]:
    """Set-point tables, drill-string overrides and whether the autodriller starts on bottom.

    - ``drill``: on bottom from t = 0 at (omega, wob);
    - ``rescue``: the drill scenario's tables under the stick-slip supervisor (the bit
      at rest at t = 0 under the stiff PI sticks and slips until the supervisor engages
      the soft loop);
    - ``startup``: off bottom by :data:`STARTUP_CLEARANCE`; rotation ramps up over
      0-10 s; at 12 s the autodriller takes over (block down at its ROP limit, tags
      bottom, holds the WOB);
    - ``connection``: drill to 30 s; pick up off bottom (manual hoist) 30-32 s; rotation
      down 33-38 s, held at rest to 42 s, up again 42-47 s; automatic WOB from 48 s;
    - ``off_bottom``: the string hanging at rest off bottom (:data:`OFF_BOTTOM_CLEARANCE`,
      or a case's own clearance), the speed set-point ramped from rest to omega over
      :data:`SPIN_UP_TIME` and held; no WOB, no hoisting: the start-up of rotation before
      drilling, where along-string friction sticks a real well's string.

    Returns
    -------
    tables : dict
        ``speed_table``, ``wob_table``, ``hoist_table`` strings.
    drillstring : dict
        Schema overrides of the drill string (``hoisting.initial_clearance``).
    on_bottom : bool
    """
    w, W = float(omega), float(wob)
    if scenario in ("drill", "rescue"):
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
    if scenario == "off_bottom":
        return ({"speed_table": _table([(0.0, 0.0), (SPIN_UP_TIME, w)]), "wob_table": _table([(0.0, 0.0)]),
                 "hoist_table": _table([(0.0, 0.0)])},
                {"hoisting.initial_clearance": OFF_BOTTOM_CLEARANCE}, False)
    raise ValueError(f"scenario {scenario!r}: choose one of {', '.join(SCENARIOS)}")
