"""The flat arrays of an assembled gear model, as the numba kernels take them.

All arrays are on the model's n free coordinates; the kernel state holds the
``slow`` ones (all of them unless some are condensed, see
:mod:`gearbif.kernels.gear_condense`). A plain named tuple of numpy arrays, defined apart from the kernels (no numba
here) so that assembling and checking a model (``gearbif case check``) does not
load numba.
"""

from collections import namedtuple

GearArrays = namedtuple(
    "GearArrays",
    [
        "minv",      # (n,) inverse masses [1/kg]
        "kb",        # (n, n) bearing stiffness [N/m] (dense: the vector field's row sums)
        "kb_ptr",    # (n+1,) int64 CSR row pointers of kb (many-column products, condensation)
        "kb_col",    # (nnz,) int64 CSR columns
        "kb_val",    # (nnz,) CSR values [N/m]
        "c",         # (n, n) always-on damping [N s/m]
        "f0",        # (n,) f(T_ref) - K_b q_ref [N]
        "ft",        # (n,) df/dT [1/m]
        "t_ref",     # (1,) reference torque [N m]
        "idx",       # (nm, 6) int64 coordinate indices
        "w",         # (nm, 6) dDelta/dq
        "dref",      # (nm,) Delta at q_ref [m]
        "b",         # (nm,) half backlash [m]
        "kbar",      # (nm,) mean stiffness [N/m]
        "kc",        # (nm, H) phase-rotated cos coefficients [N/m]
        "ks",        # (nm, H) phase-rotated sin coefficients [N/m]
        "ebar",      # (nm,) mean transmission error [m]
        "ec",        # (nm, He) phase-rotated TE cos coefficients [m]
        "es",        # (nm, He) phase-rotated TE sin coefficients [m]
        "cswitch",   # (nm,) mesh dampers acting only in contact [N s/m]
        "slow",      # (ns,) int64 coordinates in the kernel state (all n without condensation)
        "fast",      # (nf,) int64 coordinates condensed quasi-statically (not in the state)
        "fpos",      # (n,) int64 position of each coordinate in ``fast``, -1 if not condensed
        # modal coordinates of the variational equations (gearbif.model.variational_basis;
        # all empty where that basis does not apply)
        "modal_shapes",      # (n, n) mass-normalised modes Phi of K_b + sum kbar w w^T
        "modal_stiffness",   # (n,) Omega^2 [1/s^2]
        "modal_damping",     # (n,) diag(Phi^T C Phi) [1/s]
        "modal_mesh",        # (nm, n) rows w_m^T Phi
    ],
)


def full_scratch_size(nh: int, ns: int, n_mesh: int) -> int:
    """Floats of scratch of the full kernels (:mod:`gearbif.kernels.gear_full`).

    The harmonics (2 nh), then one region that one kernel uses at a time: a
    Jacobian product's scratch row on up to 2 ns + 1 columns, or the vector
    field's mesh forces and mesh stiffnesses (one float each per mesh).
    """
    return 2 * nh + max(2 * ns + 1, 2 * n_mesh)


def modal_scratch_size(nh: int, ns: int, n_mesh: int) -> int:
    """Floats of scratch of the modal Jacobian product (:mod:`gearbif.kernels.gear_modal`).

    The harmonics (2 nh), then one row per mesh on up to 2 ns + 1 columns, over
    the full kernels' region (one kernel uses it at a time). Only a model
    without condensed coordinates has the modal product, so this never meets
    the condensation's scratch.
    """
    return 2 * nh + n_mesh * (2 * ns + 1)


def condensation_scratch_size(n: int, ns: int, nf: int) -> int:
    """Floats of scratch the condensed kernels need after the full kernels' region.

    State expansion yf and its field (2n each), the factored matrix A (nf^2), a
    right-hand side (nf), an event gradient (n), then for Jacobian products on
    up to 2 ns + 1 columns the condensed rows X (nf per column) and the expanded
    columns and products (2n per column each). 0 without condensation.
    """
    if nf == 0:
        return 0
    ncol = 2 * ns + 1
    return 4 * n + nf * nf + nf + n + (nf + 4 * n) * ncol
