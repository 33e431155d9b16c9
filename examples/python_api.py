"""The Python API without an FMI host: stability of an operating point, then a simulation.

    python examples/python_api.py
"""
from drillstring import DrillStringParams
from drillstring.simulator import simulate
from drillstring_stability import analyze_point

# the paper's points B (stable) and A (unstable) of Fig. 3, then a stick-slip case
for omega, wob in [(20.0, 44.5e3), (20.0, 44.7e3), (40.0, 100e3)]:
    params = DrillStringParams().replace(**{"operating.omega": omega, "operating.wob": wob})
    point = analyze_point(params)
    verdict = "stable" if point.stable else "unstable"
    print(f"Omega = {omega:5.1f} rad/s, W0 = {wob / 1e3:6.1f} kN: {verdict}, spectral radius "
          f"{point.spectral_radius:.8f}, dominant root {point.growth_rate:+.2e} 1/s "
          f"(e-folding {1 / abs(point.growth_rate):.0f} s), {point.frequency:.3f} rad/s")

# the default run: the bit at rest at t = 0 (simulation.bit_speed_perturbation = -1)
result = simulate(DrillStringParams(), t_end=30.0, output_interval=0.01)
tail = result.time > 20.0
print(f"default run, last 10 s: bit speed {result.bit_speed[tail].min():.2f} .. "
      f"{result.bit_speed[tail].max():.2f} rad/s, stuck {100 * result.stuck[tail].mean():.1f} % "
      f"of the time, WOB {result.wob[tail].min() / 1e3:.1f} .. {result.wob[tail].max() / 1e3:.1f} kN")
