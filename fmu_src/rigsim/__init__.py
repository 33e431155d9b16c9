"""rigsim: fixed-step co-simulation of SSP systems of FMI 2.0 co-simulation FMUs.

Pieces, as in co-simulation engines:

- :mod:`rigsim.structure`: the system of an SSP (read with ``fmpy.ssp.ssd.read_ssd``):
  components, connections, parameter sets;
- :mod:`rigsim.validation`: every problem of a system before the run, at once;
- :mod:`rigsim.plan`: the exchange plan (which value goes where), from the system alone;
- :mod:`rigsim.fmi_host`: FMU loading and instances on ``fmpy.fmi2.FMU2Slave``;
- :mod:`rigsim.slots`: one component of a running master on the plan;
- :mod:`rigsim.algorithms`: Jacobi and Gauss-Seidel coupling, stepping slots;
- :mod:`rigsim.observers`: the observer interface, recording, progress bar, CSV;
- :mod:`rigsim.result`: ``RigResult`` and ``CoSimulationError``;
- :mod:`rigsim.master`: the master: initialization, stepping, observers;
- :mod:`rigsim.ecos`: the same SSP run by the Ecos engine (its ``ecos`` command line or
  ``ecospy`` in-process);
- :mod:`rigsim.ssp_writer`: writing SSD/SSV/SSP files.

Entry point: :func:`run_ssp`.

Depends on fmpy; ``drillstring`` never imports it.
"""
from __future__ import annotations

from .algorithms import Coupling, GaussSeidel, Jacobi
from .master import CoSimulationError, Master, RigResult
from .observers import Observer
from .structure import SystemStructure, SystemStructureError, load_system
from .validation import find_problems, resolve_parameters, validate

__all__ = [
    "run_ssp", "check_ssp", "RigResult", "CoSimulationError", "SystemStructureError",
    "Master", "SystemStructure", "load_system", "validate", "find_problems",
    "resolve_parameters", "Coupling", "Jacobi", "GaussSeidel", "Observer",
]


def check_ssp(ssp_path, parameters=None, parameter_set=None) -> None:
    """Validate an SSP (and caller's parameter values) without running it.

    Raises
    ------
    SystemStructureError
        Listing every problem, each naming component and variable.
    """
    with load_system(ssp_path) as system:
        validate(system, resolve_parameters(system, parameter_set, parameters))


def run_ssp(ssp_path, t_end, step, coupling="jacobi", parameters=None, engine="fmpy",
            progress=None, t_start=0.0, parameter_set=None, record_every=1, observers=(),
            **engine_options) -> RigResult:
    """Run an SSP with a fixed communication step.

    Parameters
    ----------
    ssp_path : str or pathlib.Path
        The ``.ssp`` file (zip with ``SystemStructure.ssd``, FMUs and ``.ssv`` files).
    t_end : float
        End time [s]; ``t_end - t_start`` a multiple of ``step``.
    step : float
        Communication step [s].
    coupling : {"jacobi", "gauss_seidel"} or Coupling
        Jacobi: every component sees the outputs at the start of the step;
        Gauss-Seidel: components stepped in SSD order (or ``GaussSeidel(order=[...])``),
        each seeing the newest outputs. Ecos supports Jacobi only.
    parameters : dict, optional
        ``{"instance.variable": value}`` on top of the SSD's parameter set.
    engine : {"fmpy", "ecos"}
        ``"fmpy"``: :class:`rigsim.master.Master` in this process. ``"ecos"``: the Ecos
        engine, see :func:`rigsim.ecos.run_ecos` (``engine_options``: ``mode="cli"``
        or ``"python"``, ``out_dir``, ``timeout``).
    progress : bool or None
        A tqdm bar: True, False, or None (long runs only).
    parameter_set : str, optional
        Name of the SSD parameter set (default: the only one).
    record_every : int
        Keep every n-th communication point.
    observers : sequence of rigsim.observers.Observer
        Told of the run (initialized, each step, finished); FMPy engine only.

    Returns
    -------
    RigResult
        ``time`` and every output and connected input as ``"instance.variable"``.

    Raises
    ------
    SystemStructureError
        Before the run: every problem of the SSP and the parameter values.
    CoSimulationError
        A component stopped the run (fmi2Discard/Error/Fatal or non-finite outputs);
        ``.result`` holds the rows before it.
    """
    engine = str(engine).lower()
    if engine == "ecos" and observers:
        raise ValueError("observers: the Ecos engine runs in another process; use engine='fmpy'")
    if engine == "ecos":
        from .ecos import run_ecos
        if make_coupling_name(coupling) != "jacobi":
            raise ValueError(f"coupling {coupling!r}: Ecos' fixed-step algorithm is Jacobi only")
        return run_ecos(ssp_path, t_end=t_end, step=step, parameters=parameters,
                        t_start=t_start, parameter_set=parameter_set, **engine_options)
    if engine != "fmpy":
        raise ValueError(f"engine {engine!r}: choose 'fmpy' or 'ecos'")
    if engine_options:
        raise TypeError(f"unexpected options for the fmpy engine: {sorted(engine_options)}")
    with load_system(ssp_path) as system:
        values = resolve_parameters(system, parameter_set, parameters)
        validate(system, values)
        master = Master(system, values, step, coupling)
        master.initialize(t_start, t_end)
        try:
            return master.run(t_end, record_every=record_every, progress=progress,
                              observers=observers)
        finally:
            master.terminate()


def make_coupling_name(coupling) -> str:
    from .algorithms import make_coupling
    return make_coupling(coupling).name
