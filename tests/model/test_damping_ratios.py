"""Damping ratios of the damped linear system, mode by mode.

The linearised gear (mean mesh stiffness, every tooth pair in contact) is
:math:`M\\ddot q + C\\dot q + Kq = 0`, i.e. :math:`\\dot x = Ax` with

.. math:: A = \\begin{pmatrix} 0 & I \\\\ -M^{-1}K & -M^{-1}C \\end{pmatrix}.

With modal damping :math:`C = M\\Phi\\,\\mathrm{diag}(2\\zeta_i\\omega_i)\\,\\Phi^TM`
(mass-normalised :math:`\\Phi`) and with Rayleigh damping :math:`C = \\alpha M +
\\beta K` the system decouples in the undamped modes, so every mode gives a
pair :math:`s = -\\zeta_i\\omega_i \\pm i\\omega_i\\sqrt{1-\\zeta_i^2}`:
:math:`|s| = \\omega_i` and :math:`\\zeta_i = -\\mathrm{Re}(s)/|s|`, which must be
the case's target, :math:`\\zeta_i` of Table 3 (modal; the last ratio repeating,
a repeated frequency sharing the mean of its ratios) or
:math:`\\alpha/(2\\omega_i) + \\beta\\omega_i/2` (Rayleigh).

The eigenvalues are computed independently of the model's modal analysis
(``numpy.linalg.eigvals`` of A); the targets are built here from the case's
ratios and the undamped frequencies.  Tolerances: the computed ratios deviate
from their targets by at most 2e-14 on these cases, and |s| from omega by at
most 7e-13 relative (double precision, 4 to 18 coordinates); ZETA_TOL = 1e-10
and OMEGA_RTOL = 1e-9 are margins of over 1000 above that, and ZETA_TOL is
still 2e6 times finer than the closest two targets (1.90 % for the 1758 Hz
pair against 1.92 % for the modes above).
"""

from __future__ import annotations

import numpy as np
import pytest

from gearbif.model.case import Damping
from gearbif.model.casefile import load_case
from gearbif.model.gear_model import build_model

MODAL_CASES = ("masoumi2015-rotational", "masoumi2015-translational", "example-load-dependent")
ZETA_TOL = 1e-10
OMEGA_RTOL = 1e-9
REPEATED_RTOL = 1e-6  # relative frequency difference of a repeated (degenerate) pair


def damped_modes(model, c_total=None):
    """(|s| [rad/s], zeta) of the damped linear system, one entry per oscillating mode, by |s|."""
    m = model.lin.mass
    n = m.size
    K = model.lin.k_mean
    C = model.damping if c_total is None else c_total
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-K / m[:, None], -C / m[:, None]]])
    s = np.linalg.eigvals(A)
    upper = s[s.imag > 0]
    upper = upper[np.argsort(np.abs(upper))]
    assert upper.size == n  # every mode oscillates: no rigid-body or overdamped mode here
    return np.abs(upper), -upper.real / np.abs(upper)


def undamped_frequencies(model) -> np.ndarray:
    """omega_i [rad/s] ascending, from K phi = omega^2 M phi (independently of model.modal)."""
    m = model.lin.mass
    w2 = np.linalg.eigvalsh((model.lin.k_mean / np.sqrt(m)[:, None]) / np.sqrt(m)[None, :])
    return np.sqrt(w2)


def modal_targets(omega: np.ndarray, ratios) -> np.ndarray:
    """Table 3 convention: ratios to the modes by ascending frequency, the last repeating; a repeated
    frequency gets the mean of the ratios its modes receive."""
    zeta = np.array([ratios[min(k, len(ratios) - 1)] for k in range(omega.size)])
    start = 0
    for k in range(1, omega.size + 1):
        if k == omega.size or omega[k] - omega[start] > REPEATED_RTOL * omega[start]:
            zeta[start:k] = zeta[start:k].mean()
            start = k
    return zeta


@pytest.mark.parametrize("name", MODAL_CASES)
def test_modal_damping_gives_the_target_ratio_on_every_mode(name):
    case = load_case(name)
    assert case.damping.kind == "modal"
    model = build_model(case)
    assert not np.any(model.damping_switch) and not np.any(model.lin.c_bearing)  # C is the modal matrix
    size, zeta = damped_modes(model)
    omega = undamped_frequencies(model)
    np.testing.assert_allclose(size, omega, rtol=OMEGA_RTOL)  # |s| = omega_i: the modes decouple
    target = modal_targets(omega, case.damping.modal_ratios)
    assert np.max(np.abs(zeta - target)) <= ZETA_TOL, np.c_[omega / (2 * np.pi), zeta, target]
    # the first ratios as printed in Table 3 (2.7, 1.1, 1.1, 1.92 %), where the modes are simple
    if name == "masoumi2015-rotational":
        np.testing.assert_allclose(zeta, [0.027, 0.011, 0.011, 0.0192], atol=ZETA_TOL)


@pytest.mark.parametrize("name", MODAL_CASES[1:])
def test_repeated_pairs_share_one_ratio(name):
    """The translational pairs (1758 Hz, 3352 Hz, ...) are degenerate: both members get the same
    zeta, the mean of the ratios their positions receive (1758 Hz: (2.7 + 1.1) / 2 %)."""
    model = build_model(load_case(name))
    size, zeta = damped_modes(model)
    pairs = [k for k in range(size.size - 1) if size[k + 1] - size[k] <= REPEATED_RTOL * size[k]]
    assert len(pairs) >= 4  # the model's translational modes come in pairs
    for k in pairs:
        assert abs(zeta[k] - zeta[k + 1]) <= ZETA_TOL
    assert pairs[0] == 0 and zeta[0] == pytest.approx(0.019, abs=ZETA_TOL)


@pytest.mark.parametrize("name", ["masoumi2015-rotational", "masoumi2015-translational"])
@pytest.mark.parametrize("mesh_damping", ["always", "contact"])
def test_rayleigh_damping_ratio_is_alpha_over_2_omega_plus_beta_omega_over_2(name, mesh_damping):
    """C = alpha M + beta K: zeta_i = alpha / (2 omega_i) + beta omega_i / 2 on every mode.

    With ``mesh_damping = "contact"`` the beta k-bar mesh part is switched; in contact (the
    linearisation) it acts, and C + sum_m c_m w_m w_m^T is again alpha M + beta K."""
    alpha, beta = 200.0, 5e-7  # 1/s, s: zeta from ~1 % (lowest modes) to ~0.3 (highest), all underdamped
    case = load_case(name)
    case = case.with_(damping=Damping(kind="rayleigh", rayleigh_alpha=alpha, rayleigh_beta=beta,
                                      mesh_damping=mesh_damping))
    model = build_model(case)
    w = model.lin.w
    c_total = model.damping + (w.T * model.damping_switch) @ w
    assert np.any(model.damping_switch) == (mesh_damping == "contact")
    size, zeta = damped_modes(model, c_total)
    omega = undamped_frequencies(model)
    np.testing.assert_allclose(size, omega, rtol=OMEGA_RTOL)
    target = alpha / (2 * omega) + beta * omega / 2
    assert target.max() < 1.0 and np.ptp(target) > 1e-3  # a real test: ratios differ mode to mode
    assert np.max(np.abs(zeta - target)) <= ZETA_TOL, np.c_[omega / (2 * np.pi), zeta, target]
