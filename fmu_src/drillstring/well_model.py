"""The modal model of a real well's string: N components along a survey, buoyancy and
Coulomb contact with the borehole wall (issue 13 points 3-4).

:func:`well_basis` builds the :class:`drillstring.model.ModalBasis` of a case: the
modes of the string of components (:mod:`drillstring.section_modes`, top held for the
torsion and free for the axial motion, the bit free), the Galerkin matrices of the same
weak forms as the paper's two sections (Eqs. 49-50) with each component's stiffness and
inertia, and the node set of the mud and contact integrals with the contact geometry
(:class:`ContactNodes`).  :func:`well_steady_states` is the steady drilling state of a
case: the soft-string tension (Johancsik) from the bit up with the WOB at the bit, the
buoyed weight's axial component, the mud drag and the contact friction of the steady
motion (rotation at Omega, axial speed V0), and the torque from the bit torque up.

Conventions beyond the paper's: x is the measured depth along the string (the axial
motion is along the hole); tension is the effective (buoyed) tension of the soft-string
model; the axial inertia is the component's linear mass and its rotary inertia rho J
scaled by linear mass / (rho A) (tool joints add both); the transport terms K2, K5 use
the paper's by-parts form, exact when all components share one wave speed.

Contact law at a node (``contact.*`` and the case's friction factors; the kernel and the
linearisation use :func:`drillstring.laws.wall_friction`): normal force per length
``N = |T kappa + w_b (z - (z.t) t)|`` (T the tension, kappa the path's curvature vector,
w_b the buoyed weight per length), friction ``mu(v) N`` along the sliding velocity
(axial speed, contact radius times angular speed), regularised below
``contact.regularisation_speed``: rotation takes the friction off the axial motion and
axial motion takes it off the rotation (the velocity split).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .galerkin import galerkin_matrices
from .laws import rayleigh_coefficients
from .laws import wall_friction_law as wall_friction   # on arrays (the kernel: laws.wall_friction)
from .section_modes import AXIAL_FREE_FREE, TORSIONAL_FIXED_FREE, SectionModes, section_modes
from .torque_drag import element_nodes
from .wellpath import well_path

__all__ = ["ContactNodes", "StringSections", "string_sections", "well_basis", "well_steady_states",
           "contact_node_breaks"]

_DOWN = np.array([0.0, 0.0, 1.0])
STEADY_ELEMENT_LENGTH = 5.0   # m, the longest element of the steady soft-string recurrence


@dataclass(frozen=True)
class StringSections:
    """A case's components from the surface down (index 0 the top), per-length properties."""

    names: tuple[str, ...]
    lengths: np.ndarray            # m
    starts: np.ndarray             # (N+1,) measured depth of each top, the bit last
    axial_stiffness: np.ndarray    # EA, N
    torsional_stiffness: np.ndarray  # GJ, N.m2
    mass: np.ndarray               # linear mass, kg/m
    rotary_inertia: np.ndarray     # kg.m (rho J scaled by the linear mass)
    area: np.ndarray               # steel area, m2
    polar: np.ndarray              # polar moment, m4
    outer_diameter: np.ndarray     # m
    contact_radius: np.ndarray     # m
    buoyed_weight: np.ndarray      # N/m, m g (1 - rho_mud / rho_steel)

    def component_at(self, md) -> np.ndarray:
        """Index (from the top) of the component at each measured depth (a junction belongs
        to the lower one)."""
        return np.clip(np.searchsorted(self.starts, md, side="right") - 1, 0, len(self.lengths) - 1)


def string_sections(params) -> StringSections:
    comps = params.components[::-1]           # from the surface down
    g = params.material.gravity
    arr = lambda f: np.array([f(c) for c in comps], dtype=float)  # noqa: E731
    lengths = arr(lambda c: c.length)
    mass = arr(lambda c: c.linear_mass)
    return StringSections(
        names=tuple(c.name for c in comps), lengths=lengths,
        starts=np.concatenate([[0.0], np.cumsum(lengths)]),
        axial_stiffness=arr(lambda c: c.youngs_modulus * c.area),
        torsional_stiffness=arr(lambda c: c.shear_modulus * c.polar_moment),
        mass=mass, rotary_inertia=arr(lambda c: c.density * c.polar_moment) * mass / arr(lambda c: c.density * c.area),
        area=arr(lambda c: c.area), polar=arr(lambda c: c.polar_moment), outer_diameter=arr(lambda c: c.outer_diameter),
        contact_radius=arr(lambda c: c.contact_radius),
        buoyed_weight=mass * g * arr(lambda c: c.buoyancy_factor))


@dataclass(frozen=True)
class ContactNodes:
    """The wall contact at the mud/contact nodes (``ModalBasis.mud_x``), (qm,) arrays.

    The normal force per length is ``sqrt((T k1 + g)^2 + (T k2)^2)`` with T the tension:
    ``g`` is the buoyed weight's component normal to the path (N/m) and (k1, k2) the
    curvature vector's components along it and across it (1/m).
    """

    curvature_along: np.ndarray    # k1, 1/m
    curvature_across: np.ndarray   # k2, 1/m
    normal_weight: np.ndarray      # g, N/m
    radius: np.ndarray             # contact radius, m
    mu_static: np.ndarray
    mu_kinetic: np.ndarray
    axial_stiffness: np.ndarray    # EA at the node, N
    eta_slope: np.ndarray          # (Nx, qm) axial mode slopes (the tension's change EA eta'.r)
    inclination: np.ndarray        # rad (for plots and reports)


def contact_node_breaks(params, sections: StringSections) -> np.ndarray:
    """Measured depths where the node set splits: junctions, survey stations, casing shoe."""
    L = sections.starts[-1]
    well = params.well
    breaks = list(sections.starts[1:-1]) + [s.md for s in well.survey if 0.0 < s.md < L]
    if 0.0 < well.casing_shoe_depth < L:
        breaks.append(well.casing_shoe_depth)
    return np.unique(np.concatenate([[0.0, L], np.asarray(breaks, dtype=float)]))


def _interval_nodes(breaks: np.ndarray, counts) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights, counts[i] on interval i."""
    xs, ws = [], []
    for (lo, hi), n in zip(zip(breaks[:-1], breaks[1:]), counts):
        nodes, weights = np.polynomial.legendre.leggauss(int(n))
        xs.append(lo + 0.5 * (hi - lo) * (nodes + 1.0))
        ws.append(0.5 * (hi - lo) * weights)
    return np.concatenate(xs), np.concatenate(ws)


def _mode_counts(v: dict, cutoff_hz: float):
    if cutoff_hz > 0.0:
        return None, None, 2.0 * math.pi * cutoff_hz
    return v["modes.n_axial"], v["modes.n_torsional"], None


def _modes(sec: StringSections, count, cutoff, stiffness, inertia, start, minimum: int) -> tuple[SectionModes, SectionModes]:
    """(the modes used, at least two for the Rayleigh fit)."""
    if count is None:
        used = section_modes(sec.lengths, stiffness, inertia, start, max_frequency=cutoff)
        if used.count < minimum:
            used = section_modes(sec.lengths, stiffness, inertia, start, count=minimum)
    else:
        used = section_modes(sec.lengths, stiffness, inertia, start, count=max(count, minimum))
    two = used if used.count >= 2 else section_modes(sec.lengths, stiffness, inertia, start, count=2)
    if count is not None and count < used.count:
        used = SectionModes(used.frequency[:count], used.starts, used.wavenumber[:count], used.coeffs[:count])
    return used, two


def well_basis(params):
    """The fields of the :class:`drillstring.model.ModalBasis` of the well case in ``params``."""

    v = params.to_dict()
    sec = string_sections(params)
    L = float(sec.starts[-1])
    n_x, n_t, cutoff = _mode_counts(v, v["modes.frequency_cutoff"])
    ax, ax_two = _modes(sec, n_x, cutoff, sec.axial_stiffness, sec.mass, AXIAL_FREE_FREE, 0)
    to, to_two = _modes(sec, n_t, cutoff, sec.torsional_stiffness, sec.rotary_inertia, TORSIONAL_FIXED_FREE, 1)

    # Galerkin nodes: per component, enough for products of the highest shapes
    p_max = np.max(np.vstack([ax.wavenumber, to.wavenumber]), axis=0) if ax.count else np.max(to.wavenumber, axis=0)
    counts = [v["modes.quadrature_nodes"] or max(16, 4 * max(ax.count, to.count), int(math.ceil(p * length)) + 16)
              for p, length in zip(p_max, sec.lengths)]
    x, w = _interval_nodes(sec.starts, counts)
    section = sec.component_at(x)
    # mud and contact nodes: split at every break, at most modes.node_spacing apart (and
    # at least two per interval)
    breaks = contact_node_breaks(params, sec)
    spacing = v["modes.node_spacing"]
    mud_x, mud_w = _interval_nodes(breaks, [max(2, int(math.ceil((hi - lo) / spacing - 1e-9)))
                                            for lo, hi in zip(breaks[:-1], breaks[1:])])
    mud_section = sec.component_at(mud_x)

    m_q, I_q = sec.mass[section], sec.rotary_inertia[section]
    EA_q, GJ_q = sec.axial_stiffness[section], sec.torsional_stiffness[section]
    eta, deta = ax.evaluate(x)
    psi, dpsi = to.evaluate(x)
    mud_eta, mud_deta = ax.evaluate(mud_x)
    mud_psi, _ = to.evaluate(mud_x)

    g = galerkin_matrices(w, eta, deta, psi, dpsi, m_q, EA_q, I_q, GJ_q)        # Eqs. (49)-(50)
    M1, K1, C2, K2, M2, K4, C4, K5 = (g[k] for k in ("M1", "K1", "C2", "K2", "M2", "K4", "C4", "K5"))
    ra = rayleigh_coefficients(v["damping.axial_ratio"], *ax_two.frequency[:2])
    rt = rayleigh_coefficients(v["damping.torsional_ratio"], *to_two.frequency[:2])
    hole = params.well.hole_diameter if params.well.hole_diameter is not None else v["geometry.borehole_diameter"]
    gap = tuple((hole - d) / 2.0 for d in sec.outer_diameter)
    eta_bit, _ = ax.evaluate([L])
    eta_top, _ = ax.evaluate([0.0])
    psi_bit, _ = to.evaluate([L])
    _, dpsi_top = to.evaluate([0.0])
    contact, weight = _contact_nodes(params, sec, mud_x, mud_section, mud_deta)
    return dict(
        L1=float(sec.starts[1]), L=L, density=float(params.material.density),
        area=tuple(sec.area), polar=tuple(sec.polar), outer_diameter=tuple(sec.outer_diameter), gap=gap,
        mass=float(np.sum(sec.mass * sec.lengths)), x_nodes=x, w_nodes=w, section=section, axial=ax, torsional=to,
        eta=eta, deta=deta, psi=psi, dpsi=dpsi,
        eta_bit=eta_bit[:, 0], eta_top=eta_top[:, 0], psi_bit=psi_bit[:, 0], dpsi_top=dpsi_top[:, 0],
        mud_x=mud_x, mud_w=mud_w, mud_section=mud_section, mud_eta=mud_eta, mud_psi=mud_psi,
        M1=M1, K1=K1, C1=ra[0] * M1 + ra[1] * K1, C2=C2, K2=K2,              # Eq. (31)
        M2=M2, K4=K4, C3=rt[0] * M2 + rt[1] * K4, C4=C4, K5=K5,
        rayleigh_axial=ra, rayleigh_torsional=rt,
        axial_inertia_nodes=m_q, rotary_inertia_nodes=I_q, rotary_inertia_top=float(sec.rotary_inertia[0]),
        torsional_stiffness_top=float(sec.torsional_stiffness[0]), axial_weight=weight, contact=contact,
        sections=sec)


def _contact_nodes(params, sec: StringSections, x: np.ndarray, section: np.ndarray, deta: np.ndarray):
    """The :class:`ContactNodes` at ``x`` and the axial component of the buoyed weight (N)."""
    well = params.well
    path = well_path(well)
    _, t = path.at(x)
    # curvature vector dt/ds: on a minimum-curvature arc |dt/ds| is the segment's dogleg
    # severity, in the arc's plane, normal to t (central difference of the exact arc tangent)
    h = 0.05
    lo = np.clip(x - h, 0.0, path.md[-1])
    hi = np.clip(x + h, 0.0, path.md[-1])
    # stay inside the node's own survey segment (the curvature jumps at stations)
    seg = np.clip(np.searchsorted(path.md, x, side="right") - 1, 0, len(path.md) - 2)
    lo = np.maximum(lo, path.md[seg])
    hi = np.minimum(hi, path.md[seg + 1])
    kappa = (path.at(hi)[1] - path.at(lo)[1]) / (hi - lo)[:, None]
    kappa -= np.sum(kappa * t, axis=1, keepdims=True) * t           # exactly normal to the path
    w_b = sec.buoyed_weight[section]
    grav = w_b[:, None] * (_DOWN[None, :] - (t @ _DOWN)[:, None] * t)   # normal part of the weight
    g = np.linalg.norm(grav, axis=1)
    e1 = np.where(g[:, None] > 1e-12 * np.maximum(w_b, 1.0)[:, None], grav / np.maximum(g, 1e-300)[:, None], 0.0)
    k1 = np.sum(kappa * e1, axis=1)
    k2 = np.linalg.norm(kappa - k1[:, None] * e1, axis=1)
    cased = x < well.casing_shoe_depth
    contact = ContactNodes(
        curvature_along=k1, curvature_across=k2, normal_weight=g, radius=sec.contact_radius[section],
        mu_static=np.where(cased, well.cased_friction_static, well.open_friction_static),
        mu_kinetic=np.where(cased, well.cased_friction_kinetic, well.open_friction_kinetic),
        axial_stiffness=sec.axial_stiffness[section], eta_slope=np.ascontiguousarray(deta),
        inclination=np.arccos(np.clip(t[:, 2], -1.0, 1.0)))
    # the axial component of the buoyed weight on a fine grid (cos of the inclination)
    md = element_nodes(contact_node_breaks(params, sec), sec.starts[-1], 1.0)
    mid = 0.5 * (md[:-1] + md[1:])
    _, tm = path.at(mid)
    comp = sec.component_at(mid)
    weight = float(np.sum(sec.buoyed_weight[comp] * np.diff(md) * tm[:, 2]))
    return contact, weight


def normal_force(basis, tension) -> np.ndarray:
    """Normal force per length at the contact nodes for ``tension`` (..., qm) (N/m)."""
    c = basis.contact
    return np.sqrt((tension * c.curvature_along + c.normal_weight) ** 2 + (tension * c.curvature_across) ** 2)


def well_steady_states(params, basis, omega, wob, bit, mud_laws):
    """Steady drilling of a well case at the operating points (omega, wob) (k,).

    ``bit``: (depth_of_cut, penetration_rate, delay, bit_torque), each (k,), from the
    paper's bit-rock law (Eqs. 16-18, 44, 58); ``mud_laws``: (axial drag, torsional
    torque, their slopes), each (k, N) per component (Eqs. 9-10 per length).  Returns the
    keyword arguments of :class:`drillstring.model.SteadyState`.
    """
    d0, v0, tau0, t0 = bit
    drag_s, torque_s, ax_slope_s, to_slope_s = mud_laws
    sec = basis.sections
    c = basis.contact
    cp = params.contact
    k = len(omega)
    on = params.contact.on
    # --- the soft-string recurrence from the bit up on a fine element grid ------------
    path = well_path(params.well)
    md = element_nodes(contact_node_breaks(params, sec), basis.L, STEADY_ELEMENT_LENGTH)
    _, tan = path.at(md)
    ds = np.diff(md)
    mid = 0.5 * (md[:-1] + md[1:])
    comp = sec.component_at(mid)
    t_avg = tan[:-1] + tan[1:]
    t_avg /= np.linalg.norm(t_avg, axis=1, keepdims=True)
    cos_avg = t_avg @ _DOWN
    curv = tan[1:] - tan[:-1]                                     # the element's change of tangent
    w_b = sec.buoyed_weight[comp]
    grav = (w_b * ds)[:, None] * (_DOWN[None, :] - cos_avg[:, None] * t_avg)
    cased = mid < params.well.casing_shoe_depth
    w = params.well
    mus = np.where(cased, w.cased_friction_static, w.open_friction_static)
    muk = np.where(cased, w.cased_friction_kinetic, w.open_friction_kinetic)
    radius = sec.contact_radius[comp]
    n_el = len(ds)
    tension = np.empty((n_el + 1, k))
    torque = np.empty((n_el + 1, k))
    load = np.empty((n_el, k))            # d tension / ds (N/m): w cos - mud - contact
    twist_load = np.empty((n_el, k))      # torque per length (N.m/m): mud + contact
    T = -np.asarray(wob, dtype=float)     # compression at the bit: the WOB
    M = np.asarray(t0, dtype=float).copy()
    tension[n_el], torque[n_el] = T, M
    for i in range(n_el - 1, -1, -1):
        j = comp[i]
        if on:
            vec = T[:, None] * curv[i][None, :] + grav[i][None, :]
            normal = np.sqrt(np.sum(vec * vec, axis=1)) / ds[i]
            fa, ft = wall_friction(v0, radius[i] * omega, normal, mus[i], muk[i], cp.regularisation_speed,
                                   cp.stribeck_speed)
        else:
            fa = ft = np.zeros(k)
        load[i] = w_b[i] * cos_avg[i] - drag_s[:, j] - fa
        twist_load[i] = torque_s[:, j] + radius[i] * ft
        T = T + load[i] * ds[i]
        M = M + twist_load[i] * ds[i]
        tension[i], torque[i] = T, M
    # --- on the Galerkin nodes (strain, twist) and on the mud/contact nodes -------------
    x, xs = basis.x_nodes, basis.section
    EA_q, GJ_q = sec.axial_stiffness[xs], sec.torsional_stiffness[xs]
    interp = lambda prof, at: _interp_rows(md, prof, at)  # noqa: E731   (k, len(at))
    element = lambda prof, at: prof[np.clip(np.searchsorted(md, at, side="right") - 1, 0, n_el - 1)].T  # noqa: E731
    strain = interp(tension, x) / EA_q
    curvature = -element(load, x) / EA_q
    twist_rate = -interp(torque, x) / GJ_q
    twist_curv = element(twist_load, x) / GJ_q
    mx, msec = basis.mud_x, basis.mud_section
    node_tension = interp(tension, mx)
    mud_nodes = lambda pair: pair[:, msec]  # noqa: E731
    if on:
        n_q = normal_force(basis, node_tension)
        fa_q, ft_q = wall_friction(v0[:, None], c.radius * omega[:, None], n_q, c.mu_static, c.mu_kinetic,
                                   cp.regularisation_speed, cp.stribeck_speed)
        tq_q = c.radius * ft_q
    else:
        fa_q = tq_q = np.zeros((k, len(mx)))
    drag_q, torque_q = mud_nodes(drag_s), mud_nodes(torque_s)
    mud_force, mud_torque = drag_q @ basis.mud_w, torque_q @ basis.mud_w
    contact_force, contact_torque = fa_q @ basis.mud_w, tq_q @ basis.mud_w
    hook = basis.axial_weight - wob - mud_force - contact_force     # Eq. (19) with the steady drags
    m_q, I_q = basis.axial_inertia_nodes, basis.rotary_inertia_nodes
    wa, wj = m_q * basis.w_nodes, I_q * basis.w_nodes
    return dict(
        omega=omega, wob=wob, depth_of_cut=d0, penetration_rate=v0, delay=tau0, bit_torque=t0,
        hook_load=hook, mud_force=mud_force, mud_torque=mud_torque,
        surface_torque=t0 + mud_torque + contact_torque,
        axial_strain=strain, axial_curvature=curvature, twist_rate=twist_rate, twist_curvature=twist_curv,
        axial_drag=drag_q, torsional_drag=torque_q,
        axial_drag_slope=mud_nodes(ax_slope_s), torsional_drag_slope=mud_nodes(to_slope_s),
        int_eta_inertia=(wa * (1.0 + strain)) @ basis.eta.T,
        int_eta_curvature=(wa * curvature) @ basis.eta.T,
        int_psi_inertia=(wj * twist_rate) @ basis.psi.T,
        int_psi_curvature=(wj * twist_curv) @ basis.psi.T,
        contact_force=contact_force, contact_torque=contact_torque,
        contact_axial_drag=fa_q, contact_torsional_drag=tq_q, node_tension=node_tension,
        profile_md=md, profile_tension=tension.T, profile_torque=torque.T)


def _interp_rows(xp: np.ndarray, fp: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Linear interpolation of the columns of ``fp`` (len(xp), k) at ``x`` -> (k, len(x))."""
    i = np.clip(np.searchsorted(xp, x, side="right") - 1, 0, len(xp) - 2)
    f = (x - xp[i]) / (xp[i + 1] - xp[i])
    return (fp[i] * (1.0 - f)[:, None] + fp[i + 1] * f[:, None]).T
