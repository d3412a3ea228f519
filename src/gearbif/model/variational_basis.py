"""Modal coordinates for the variational equations of the full model.

Inside one contact state the gear's Jacobian is (time in mesh cycles, f = f_m)

.. math::
    J(\\tau) = \\begin{pmatrix} 0 & I \\\\ -\\frac{M^{-1}}{f^2}
        \\big[K_b + \\sum_{m \\in S} k_m(\\tau)\\, w_m w_m^T\\big] & -\\frac{M^{-1} C}{f} \\end{pmatrix}.

With ``K_ref = K_b + sum_m kbar_m w_m w_m^T`` (every mesh at its mean
stiffness) and its mass-normalised modes, ``K_ref Phi = M Phi Omega^2``,
``Phi^T M Phi = I``, the change of coordinates ``V = T W``,
``T = diag(Phi, Phi)``, turns the bottom blocks into

.. math::
    -\\frac{1}{f^2}\\Big[\\Omega^2 + \\sum_m s_m(\\tau)\\, g_m g_m^T\\Big], \\qquad
    -\\frac{1}{f}\\,\\Phi^T C \\Phi, \\qquad
    g_m = \\Phi^T w_m, \\quad s_m = k_m(\\tau)\\,[m \\in S] - \\bar k_m,

a diagonal matrix plus one rank-one term per mesh, where ``Phi^T C Phi`` is
diagonal: modal damping (built on these modes) and Rayleigh damping on
``K_ref`` are, bearing dampers or mesh dampers acting always generally are not.
A product ``J_W W`` on 2n columns then costs about 2 n (n + 2 n_mesh) per
column instead of the dense damping product and the stiffness rows of the
physical coordinates (:func:`gearbif.kernels.gear_modal.jvp_modal_product`).

An explicit Runge-Kutta method commutes with a constant change of
coordinates of a linear system, so on the same steps ``T W(tau) T^{-1}`` is the
physical monodromy up to rounding. Across an event the saltation matrix must
be transformed too; the basis is offered only where the vector field is
continuous across every event (no mesh damper switched by the contact), so
that the saltation matrix is the identity in any coordinates.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

#: Largest off-diagonal entry of Phi^T C Phi, relative to its largest entry, that counts
#: as diagonal (round-off of the paper cases: 4e-16; the translational case with an 800 N s/m
#: sun-planet mesh damper acting always: 2.0e-2, with a 2000 N s/m sun bearing damper: 9.3e-3).
DIAGONAL_RTOL = 1e-12


def modal_product_arrays(mass: np.ndarray, k_bearing: np.ndarray, w: np.ndarray,
                         kbar: np.ndarray, damping_always: np.ndarray,
                         damping_switch: np.ndarray, condensed: bool):
    """``(shapes, stiffness, damping, mesh)`` of the modal product, or empty arrays.

    Parameters
    ----------
    mass : (n,) masses [kg]; k_bearing : (n, n) K_b [N/m]; w : (nm, n) mesh
        gradients; kbar : (nm,) mean mesh stiffnesses [N/m];
        damping_always : (n, n) C [N s/m]; damping_switch : (nm,) switched mesh dampers.
    condensed : bool
        The model condenses coordinates (its kernel state is not all of them).

    Returns
    -------
    shapes : (n, n) Phi, mass-normalised, columns the modes of K_ref.
    stiffness : (n,) diag(Phi^T K_ref Phi) = Omega^2 [1/s^2].
    damping : (n,) diag(Phi^T C Phi) [1/s].
    mesh : (nm, n) rows g_m^T = w_m^T Phi.

    All four are empty (shape 0 along every axis) when the basis does not apply:
    condensed coordinates, a mesh damper switched by the contact (the field
    jumps at events), or a damping matrix that the modes do not diagonalise.
    """
    n = mass.shape[0]
    empty = (np.zeros((0, 0)), np.zeros(0), np.zeros(0), np.zeros((0, 0)))
    if condensed or np.any(np.asarray(damping_switch) != 0.0) or n == 0:
        return empty
    k_ref = k_bearing + (w.T * kbar) @ w
    k_ref = 0.5 * (k_ref + k_ref.T)
    _, phi = scipy.linalg.eigh(k_ref, np.diag(mass))
    c_modal = phi.T @ damping_always @ phi
    scale = float(np.max(np.abs(c_modal), initial=0.0))
    off = c_modal - np.diag(np.diag(c_modal))
    if float(np.max(np.abs(off), initial=0.0)) > DIAGONAL_RTOL * scale:
        return empty
    stiffness = np.diag(phi.T @ k_ref @ phi).copy()
    return (np.ascontiguousarray(phi), stiffness, np.diag(c_modal).copy(),
            np.ascontiguousarray(w @ phi))


def to_modal(mass: np.ndarray, shapes: np.ndarray, V: np.ndarray) -> np.ndarray:
    """``T^{-1} V`` with ``T^{-1} = diag(Phi^T M, Phi^T M)`` (V: (2n, m))."""
    n = shapes.shape[0]
    pm = shapes.T * mass
    return np.ascontiguousarray(np.vstack([pm @ V[:n], pm @ V[n:]]))


def from_modal(shapes: np.ndarray, W: np.ndarray) -> np.ndarray:
    """``T W`` with ``T = diag(Phi, Phi)`` (W: (2n, m))."""
    n = shapes.shape[0]
    return np.ascontiguousarray(np.vstack([shapes @ W[:n], shapes @ W[n:]]))
