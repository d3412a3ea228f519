"""The modal coordinates of the variational equations (gearbif.model.variational_basis).

The basis is the mass-normalised modes of K_ref = K_b + sum kbar w w^T. It is offered
only where it diagonalises the damping and the vector field is continuous across the
contact events; the Jacobian product in it must be the physical Jacobian, similarity
transformed. Tolerances: the measured round-off (largest entries below 4e-15 relative
on the paper cases) with a margin of about 100.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gearbif.kernels import gear as gk
from gearbif.model.casefile import load_case, validate_case
from gearbif.model.gear_model import build_model
from gearbif.model.variational_basis import from_modal, to_modal

ROUND_OFF = 1e-12

pytestmark = pytest.mark.filterwarnings("ignore::gearbif.model.case.CaseWarning")


def _dense_mesh_gradients(arrays) -> np.ndarray:
    n, nm = arrays.minv.shape[0], arrays.kbar.shape[0]
    W = np.zeros((nm, n))
    for m in range(nm):
        for j in range(6):
            W[m, arrays.idx[m, j]] += arrays.w[m, j]
    return W


def _variant(**changes):
    case = load_case("masoumi2015-translational")
    return validate_case(replace(case, name="variant", **changes))


@pytest.mark.parametrize("name", ["masoumi2015-rotational", "masoumi2015-translational"])
def test_the_modes_diagonalise_the_mean_stiffness_and_the_damping(name):
    model = build_model(load_case(name))
    A = model.arrays
    phi = A.modal_shapes
    n = model.n
    assert phi.shape == (n, n)
    M = np.diag(1.0 / A.minv)
    W = _dense_mesh_gradients(A)
    k_ref = A.kb + (W.T * A.kbar) @ W
    assert np.abs(phi.T @ M @ phi - np.eye(n)).max() <= ROUND_OFF
    K = phi.T @ k_ref @ phi
    assert np.abs(K - np.diag(A.modal_stiffness)).max() <= ROUND_OFF * np.abs(K).max()
    C = phi.T @ A.c @ phi
    assert np.abs(C - np.diag(A.modal_damping)).max() <= ROUND_OFF * np.abs(C).max()
    np.testing.assert_allclose(A.modal_mesh, W @ phi, rtol=0, atol=ROUND_OFF * np.abs(W @ phi).max())
    # the same frequencies as the model's modal analysis (the paper's Table 3 case)
    np.testing.assert_allclose(np.sqrt(np.maximum(A.modal_stiffness, 0.0)), model.modal.omega,
                               rtol=1e-10)
    V = np.random.default_rng(1).normal(size=(2 * n, 5))
    back = from_modal(phi, to_modal(1.0 / A.minv, phi, V))
    assert np.abs(back - V).max() <= ROUND_OFF * np.abs(V).max()


def test_the_basis_is_offered_only_where_it_holds():
    """Condensed coordinates, mesh dampers switched by the contact, and a damping matrix the
    modes do not diagonalise (mesh dampers that always act beside modal damping) have none;
    Rayleigh damping on the mean stiffness does."""
    base = load_case("masoumi2015-translational")
    rayleigh = replace(base.damping, kind="rayleigh", modal_ratios=(), rayleigh_alpha=20.0,
                       rayleigh_beta=3e-8)
    has = {
        "paper": build_model(base),
        "rayleigh": build_model(_variant(damping=rayleigh)),
        "rayleigh switched": build_model(_variant(damping=replace(rayleigh,
                                                                    mesh_damping="contact"))),
        "modal + mesh dampers": build_model(_variant(
            sun_planet=replace(base.sun_planet, damping=800.0))),
        "condensed": build_model(replace(base, condense_above_hz=1e5)),
    }
    sizes = {k: m.arrays.modal_stiffness.size for k, m in has.items()}
    assert sizes == {"paper": 18, "rayleigh": 18, "rayleigh switched": 0,
                     "modal + mesh dampers": 0, "condensed": 0}
    for model in has.values():
        A = model.arrays
        empty = A.modal_stiffness.size == 0
        assert (A.modal_shapes.size == 0) == empty and (A.modal_mesh.size == 0) == empty


@pytest.mark.parametrize("name", ["masoumi2015-rotational", "masoumi2015-translational"])
def test_the_modal_product_is_the_jacobian_in_modal_coordinates(name):
    """T (J_W X) equals J (T X) for every contact state of one mesh (drive, separated, back)
    and at several times, against the dense Jacobian of the physical coordinates."""
    model = build_model(load_case(name))
    A = model.arrays
    n2 = 2 * model.n
    args = model.args(2100.0)
    phi = A.modal_shapes
    X = np.random.default_rng(7).normal(size=(n2, n2))
    y = np.zeros(n2)
    for state in (1, 0, -1):
        mode = np.ones(model.n_mesh, dtype=np.int64)
        mode[model.n_mesh - 1] = state
        for tau in (0.0, 0.37, 0.81):
            J = np.empty((n2, n2))
            gk.gear_jacobian(tau, y, mode, args, J)
            out = np.empty((n2, n2))
            gk.jvp_modal_full(tau, y, mode, args, X, out)
            expected = J @ from_modal(phi, X)
            got = from_modal(phi, out)
            assert np.abs(got - expected).max() <= ROUND_OFF * np.abs(expected).max()
