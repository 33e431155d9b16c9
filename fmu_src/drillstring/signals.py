"""Names, units and descriptions of the simulator's inputs and outputs (FMU variables)."""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Signal", "INPUTS", "OUTPUTS"]


@dataclass(frozen=True)
class Signal:
    name: str
    unit: str
    description: str
    kind: type = float


INPUTS: tuple[Signal, ...] = (
    Signal("omega_top", "rad/s", "Surface rotary speed imposed at the top of the string "
           "(held at operating.omega when never set)"),
    Signal("hook_load", "N", "Hook load at the top of the string (held at the value implied by "
           "operating.wob, H0 = M*g - W0 - steady mud drag, when never set)"),
)

OUTPUTS: tuple[Signal, ...] = (
    Signal("bit_speed", "rad/s", "Angular speed of the bit"),
    Signal("bit_velocity", "m/s", "Axial velocity of the bit (downward positive)"),
    Signal("wob", "N", "Weight on bit W(t): axial bit-rock force"),
    Signal("tob", "N.m", "Torque on bit T(t)"),
    Signal("depth_of_cut", "m", "Depth of cut per revolution d(t) = n*(u_b(t) - u_b(t - tau))"),
    Signal("delay", "s", "Bit-rock delay tau(t) between two blades"),
    Signal("surface_torque", "N.m", "Torque at the top of the string"),
    Signal("bit_depth", "m", "Axial position of the bit from its position at t = 0 (downward positive)"),
    Signal("stuck", "", "True while the bit sticks (|bit speed| inside friction.stick_band, held)", bool),
    Signal("off_bottom", "", "True while the bit is off bottom (depth of cut <= 0: bit bounce)", bool),
)
