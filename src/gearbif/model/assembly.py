"""Assemble a :class:`~gearbif.model.case.Case` into matrices and kernel arrays.

Coordinates are the 3N+9 of the paper's Table 7 with rotations as arc lengths
u = r theta (see :mod:`gearbif.model.case`). Locked DOFs are removed (held at
zero). The mesh deflections are linear forms ``Delta_m = w_m . q`` (paper Eq. 3
and Delta_rn; ERRATA item 4):

.. math::
    \\Delta_{sn} &= (x_n - x_s)\\sin(\\psi_n - \\alpha_s) - (y_n - y_s)\\cos(\\psi_n - \\alpha_s) + u_s + u_n\\\\
    \\Delta_{rn} &= -(x_r - x_n)\\sin(\\psi_n + \\alpha_r) + (y_r - y_n)\\cos(\\psi_n + \\alpha_r) + u_r - u_n

and every force follows from the potential ``1/2 k(t) g(Delta)^2`` plus the
bearing springs, so the stiffness matrices are symmetric by construction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kernels.arrays import GearArrays
from .case import AXES, Case, CaseError
from .variational_basis import modal_product_arrays

SWITCHING = "contact"


@dataclass(frozen=True)
class MeshInfo:
    """Static description of one mesh: name, family, planet and gradient (full coordinates)."""

    name: str
    family: str          # "sun_planet" | "ring_planet"
    planet: int          # 0-based
    gradient: np.ndarray  # (3N+9,) dDelta/dq
    half_backlash: float
    mean_stiffness: float


def body_names(planets: int) -> list[str]:
    """Bodies in Table 7 order."""
    return ["sun", "ring"] + [f"planet{n + 1}" for n in range(planets)] + ["carrier"]


def dof_index(planets: int) -> dict[str, int]:
    """Map 'body.axis' -> full coordinate index."""
    out = {}
    for b, name in enumerate(body_names(planets)):
        for a, axis in enumerate(AXES):
            out[f"{name}.{axis}"] = 3 * b + a
    return out


def _body_of(case: Case, name: str):
    return case.planet if name.startswith("planet") else getattr(case, name)


def mass_vector(case: Case) -> np.ndarray:
    """Diagonal of the full mass matrix, (m, m, I/r^2) per body [kg]."""
    out = []
    for name in body_names(case.planets):
        body = _body_of(case, name)
        out += [body.mass, body.mass, body.inertia_over_r2]
    return np.array(out, dtype=float)


def mesh_infos(case: Case) -> list[MeshInfo]:
    """Sun-planet meshes 0..N-1 then ring-planet meshes N..2N-1."""
    n_full = 3 * case.planets + 9
    idx = dof_index(case.planets)
    psi = np.radians(np.asarray(case.angles_deg(), dtype=float))
    a_s = np.radians(case.sun_planet.pressure_angle_deg)
    a_r = np.radians(case.ring_planet.pressure_angle_deg)
    out = []
    for n in range(case.planets):
        w = np.zeros(n_full)
        p = f"planet{n + 1}"
        sa, ca = np.sin(psi[n] - a_s), np.cos(psi[n] - a_s)
        w[idx[f"{p}.x"]] += sa
        w[idx["sun.x"]] -= sa
        w[idx[f"{p}.y"]] -= ca
        w[idx["sun.y"]] += ca
        w[idx["sun.theta"]] += 1.0
        w[idx[f"{p}.theta"]] += 1.0
        out.append(MeshInfo(f"sun-planet{n + 1}", "sun_planet", n, w,
                            case.sun_planet.half_backlash, case.sun_planet.mean_stiffness))
    for n in range(case.planets):
        w = np.zeros(n_full)
        p = f"planet{n + 1}"
        sr, cr = np.sin(psi[n] + a_r), np.cos(psi[n] + a_r)
        w[idx["ring.x"]] -= sr
        w[idx[f"{p}.x"]] += sr
        w[idx["ring.y"]] += cr
        w[idx[f"{p}.y"]] -= cr
        w[idx["ring.theta"]] += 1.0
        w[idx[f"{p}.theta"]] -= 1.0
        out.append(MeshInfo(f"ring-planet{n + 1}", "ring_planet", n, w,
                            case.ring_planet.half_backlash, case.ring_planet.mean_stiffness))
    return out


def _bearing_matrix(case: Case, translational: str, torsional: str) -> np.ndarray:
    """Bearing stiffness (or damping) matrix in full coordinates.

    ``translational`` / ``torsional`` name the Body attributes to use
    (``bearing_stiffness``/``torsional_stiffness`` or the damping pair).
    Torsional values [N m/rad] act on u = r theta as value / r^2.
    """
    n_full = 3 * case.planets + 9
    idx = dof_index(case.planets)
    K = np.zeros((n_full, n_full))
    for name in ("sun", "ring", "carrier"):
        body = getattr(case, name)
        kt = getattr(body, translational)
        K[idx[f"{name}.x"], idx[f"{name}.x"]] += kt
        K[idx[f"{name}.y"], idx[f"{name}.y"]] += kt
        K[idx[f"{name}.theta"], idx[f"{name}.theta"]] += getattr(body, torsional) / body.radius**2
    psi = np.radians(np.asarray(case.angles_deg(), dtype=float))
    kp = getattr(case.planet, translational)
    for n in range(case.planets):
        p = f"planet{n + 1}"
        a = np.zeros(n_full)
        a[idx[f"{p}.x"]] = 1.0
        a[idx["carrier.x"]] = -1.0
        a[idx["carrier.theta"]] = np.sin(psi[n])
        b = np.zeros(n_full)
        b[idx[f"{p}.y"]] = 1.0
        b[idx["carrier.y"]] = -1.0
        b[idx["carrier.theta"]] = -np.cos(psi[n])
        K += kp * (np.outer(a, a) + np.outer(b, b))
    return K


@dataclass(frozen=True)
class LinearModel:
    """Linearised (mean-stiffness, all-in-contact) model in the free coordinates."""

    case: Case
    free: np.ndarray            # (n,) indices of the free coordinates in the full set
    dof_names: tuple[str, ...]  # names of the free coordinates
    mass: np.ndarray            # (n,) diagonal of M [kg]
    k_bearing: np.ndarray       # (n, n) [N/m]
    c_bearing: np.ndarray       # (n, n) explicit bearing dampers [N s/m]
    meshes: tuple[MeshInfo, ...]
    w: np.ndarray               # (nm, n) mesh gradients in free coordinates
    k_mean: np.ndarray          # (n, n) K_b + sum kbar w w^T

    @property
    def n(self) -> int:
        return self.free.shape[0]


def linear_model(case: Case) -> LinearModel:
    """Mass, stiffness and mesh gradients of ``case`` with its locked DOFs removed."""
    idx = dof_index(case.planets)
    locked = set()
    for name in case.locked:
        if name not in idx:
            raise CaseError(f"constraints.locked: unknown DOF '{name}'")
        locked.add(idx[name])
    free = np.array([i for i in range(3 * case.planets + 9) if i not in locked], dtype=np.int64)
    if free.size == 0:
        raise CaseError("constraints.locked: every DOF is locked, nothing is left to move")
    names_full = case.dof_names()
    meshes = tuple(mesh_infos(case))
    Kb = _bearing_matrix(case, "bearing_stiffness", "torsional_stiffness")[np.ix_(free, free)]
    Cb = _bearing_matrix(case, "bearing_damping", "torsional_damping")[np.ix_(free, free)]
    W = np.array([m.gradient[free] for m in meshes])
    kbar = np.array([m.mean_stiffness for m in meshes])
    Kmean = Kb + (W.T * kbar) @ W
    return LinearModel(case, free, tuple(names_full[i] for i in free), mass_vector(case)[free],
                       Kb, Cb, meshes, W, Kmean)


def _mesh_phases(case: Case, family: str) -> np.ndarray:
    mesh = getattr(case, family)
    if mesh.phase is None:
        return np.zeros(case.planets)
    return np.asarray(mesh.phase, dtype=float)


def _pad(rows: list[tuple[float, ...]]) -> np.ndarray:
    width = max((len(r) for r in rows), default=0)
    out = np.zeros((len(rows), width))
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def kernel_arrays(lin: LinearModel, damping_always: np.ndarray, damping_switch: np.ndarray,
                  q_ref: np.ndarray, torque_ref: float, condensed: tuple[int, ...] = ()) -> GearArrays:
    """Flat arrays for :mod:`gearbif.kernels.gear` around the reference state ``q_ref``.

    ``condensed``: indices of the free coordinates condensed quasi-statically
    (:mod:`gearbif.model.condensation`); the kernel state holds the others.
    """
    case = lin.case
    n = lin.n
    nm = len(lin.meshes)
    idx6 = np.zeros((nm, 6), dtype=np.int64)
    w6 = np.zeros((nm, 6))
    for m in range(nm):
        nz = np.flatnonzero(lin.w[m])
        if nz.size > 6:
            raise AssertionError("a mesh touches more than six coordinates")
        idx6[m, : nz.size] = nz
        w6[m, : nz.size] = lin.w[m, nz]
    fams = [mi.family for mi in lin.meshes]
    meshes = [getattr(case, f) for f in fams]
    gammas = np.concatenate([_mesh_phases(case, "sun_planet"), _mesh_phases(case, "ring_planet")])
    ft = torque_direction(lin)
    f_ref = torque_ref * ft
    kc, ks = phase_rotated(_pad([tuple(m.cos) for m in meshes]),
                           _pad([tuple(m.sin) for m in meshes]), gammas)
    ec, es = phase_rotated(_pad([tuple(m.error_cos) for m in meshes]),
                           _pad([tuple(m.error_sin) for m in meshes]), gammas)
    ebar = np.array([m.error_mean for m in meshes])
    if ec.shape[1] == 0 and np.any(ebar != 0.0):
        # the kernels test ec.shape[1] > 0 for "has transmission error"
        ec = np.zeros((nm, 1))
        es = np.zeros((nm, 1))
    fast = np.array(sorted(condensed), dtype=np.int64)
    fpos = np.full(n, -1, dtype=np.int64)
    fpos[fast] = np.arange(fast.size)
    kb = np.ascontiguousarray(lin.k_bearing)
    rows, cols = np.nonzero(kb)
    kb_ptr = np.searchsorted(rows, np.arange(lin.n + 1)).astype(np.int64)
    kbar = np.array([mi.mean_stiffness for mi in lin.meshes])
    shapes, stiffness, modal_c, modal_w = modal_product_arrays(
        lin.mass, kb, lin.w, kbar, damping_always, damping_switch, bool(fast.size))
    return GearArrays(
        minv=1.0 / lin.mass,
        kb=kb,
        kb_ptr=kb_ptr,
        kb_col=cols.astype(np.int64),
        kb_val=kb[rows, cols].copy(),
        c=np.ascontiguousarray(damping_always),
        f0=f_ref - lin.k_bearing @ q_ref,
        ft=ft,
        t_ref=np.array([torque_ref]),
        idx=idx6,
        w=w6,
        dref=lin.w @ q_ref,
        b=np.array([mi.half_backlash for mi in lin.meshes]),
        kbar=kbar,
        kc=kc,
        ks=ks,
        ebar=ebar,
        ec=ec,
        es=es,
        cswitch=np.ascontiguousarray(damping_switch),
        slow=np.array([i for i in range(n) if i not in fast], dtype=np.int64),
        fast=fast,
        fpos=fpos,
        modal_shapes=shapes,
        modal_stiffness=stiffness,
        modal_damping=modal_c,
        modal_mesh=modal_w,
    )


def phase_rotated(a: np.ndarray, b: np.ndarray, gamma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of the series in the harmonics of tau from those in tau - gamma.

    a_h cos(h theta_m) + b_h sin(h theta_m) with theta_m = 2 pi (tau - gamma_m)
    equals P_h cos(2 pi h tau) + Q_h sin(2 pi h tau), with
    P = a cos(2 pi h gamma) - b sin(2 pi h gamma), Q = a sin(2 pi h gamma) + b cos(2 pi h gamma),
    so the kernels evaluate cos/sin of 2 pi h tau once for all meshes.
    """
    h = np.arange(1, a.shape[1] + 1)
    phi = 2.0 * np.pi * np.outer(gamma, h)
    return a * np.cos(phi) - b * np.sin(phi), a * np.sin(phi) + b * np.cos(phi)


def torque_direction(lin: LinearModel) -> np.ndarray:
    """Generalised force per unit sun torque on the free coordinates (1/r_bs on u_s)."""
    ft = np.zeros(lin.n)
    name = "sun.theta"
    if name in lin.dof_names:
        ft[lin.dof_names.index(name)] = 1.0 / lin.case.sun.radius
    return ft
