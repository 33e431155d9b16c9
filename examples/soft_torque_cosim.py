"""Rig-control co-simulation: drillstring.fmu under FMPy with a soft-torque top-drive controller.

The controller is the classic impedance-matching ("soft torque") law: the surface speed
gives way to the surface torque, omega_top = Omega - g (T_surface - T_steady) / Z, with
Z = J_pipe sqrt(G rho) the torsional impedance of the drill pipe.  With g = 0 the default
run (bit at rest at t = 0) settles into stick-slip; with g = 1 the torsional waves are
absorbed at the top and the bit turns smoothly.

    make fmu && .venv/bin/python examples/soft_torque_cosim.py [drillstring.fmu]
"""
import math
import shutil
import sys

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def run(fmu_path: str, gain: float, t_end: float = 60.0, step: float = 0.01):
    md = read_model_description(fmu_path)
    refs = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(fmu_path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=f"drillstring_gain_{gain}")
    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        omega, = fmu.getReal([refs["operating.omega"]])
        rho, shear = fmu.getReal([refs["material.density"], refs["material.shear_modulus"]])
        do, di = fmu.getReal([refs["geometry.pipe_outer_diameter"], refs["geometry.pipe_inner_diameter"]])
        impedance = math.pi / 32 * (do ** 4 - di ** 4) * math.sqrt(shear * rho)
        torque_ref, = fmu.getReal([refs["surface_torque"]])
        t, omega_top, history = 0.0, omega, []
        while t < t_end - 1e-9:
            fmu.setReal([refs["omega_top"]], [omega_top])
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
            t += step
            bit_speed, torque = fmu.getReal([refs["bit_speed"], refs["surface_torque"]])
            stuck, = fmu.getBoolean([refs["stuck"]])
            history.append((t, bit_speed, torque, stuck))
            omega_top = omega - gain * (torque - torque_ref) / impedance   # the controller
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzipped, ignore_errors=True)
    return history


if __name__ == "__main__":
    path = sys.argv[1] if len(sys.argv) > 1 else "drillstring.fmu"
    for gain in (0.0, 1.0):
        tail = [h for h in run(path, gain) if h[0] > 40.0]
        speeds = [h[1] for h in tail]
        stuck = sum(h[3] for h in tail) / len(tail)
        print(f"soft-torque gain {gain}: bit speed {min(speeds):6.2f} .. {max(speeds):6.2f} rad/s "
              f"over the last 20 s, stuck {100 * stuck:4.1f} % of the time")
