"""Kernels of a condensed model against the numpy reference and finite differences.

A condensed coordinate (``[constraints] condense_above_hz``) has no inertia and
no damping: at every instant its own rows of the equations of motion balance
statically in the current contact state. The reference below builds that
from the independent numpy model of the paper's equations
(``model/reference.py``): the reference acceleration is affine in the
condensed positions within one contact state, so one Newton step with the
reference Jacobian makes the condensed rows vanish exactly; the slow rows of
the acceleration at that state are the reduced vector field.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gearbif.kernels import gear as gk
from gearbif.model import reference as R
from gearbif.model.casefile import load_case, validate_case
from gearbif.model.gear_model import build_model

from kernel_calls import dispatched, kernel_jac, kernel_mode, kernel_rhs  # noqa: E402

RHS_RTOL = 1e-10        # the reference solves for z_f with its own (dense) Jacobian
FD_RTOL = 1e-6
MARGIN = 0.05           # every event function at least this fraction of the backlash from 0

pytestmark = pytest.mark.filterwarnings("ignore::gearbif.model.case.CaseWarning")


def _user_case():
    """The paper's translational case with transmission error, phases and switched Rayleigh damping."""
    case = load_case("masoumi2015-translational")
    sp = replace(case.sun_planet, error_mean=3e-6, error_cos=(4e-6, -1e-6), error_sin=(2e-6, 0.0))
    rp = replace(case.ring_planet, error_cos=(-3e-6, 0.0), error_sin=(1e-6, 5e-7))
    return validate_case(replace(case, name="condensed-user", sun_planet=sp, ring_planet=rp,
                                 damping=replace(case.damping, kind="rayleigh", modal_ratios=(),
                                                 rayleigh_alpha=20.0, rayleigh_beta=3e-8,
                                                 mesh_damping="contact")))


CASES = {
    "ring-rotation": (load_case("masoumi2015-translational"), 1e5),
    "three-supports": (load_case("masoumi2015-translational"), 2e4),
    "user": (_user_case(), 3e4),
}
MODELS: dict = {}
RUN = (2100.0, 900.0, 0.37)     # mesh frequency [Hz], torque [N m], kernel time tau


def model_of(name):
    if name not in MODELS:
        case, cut = CASES[name]
        MODELS[name] = build_model(replace(case, condense_above_hz=cut))
    return MODELS[name]


def kernel_events(args, tau, y, mode, nev):
    out = np.empty(nev)
    gk.kernels_for(args).events(float(tau), np.ascontiguousarray(y), mode, args, out)
    return out


def states(model, count, seed):
    """Random states inside one contact state each (every event |h| > MARGIN b)."""
    f, T, tau = RUN
    args = model.args(f, T)
    b = float(np.max(model.arrays.b))
    rng = np.random.default_rng(seed)
    out, seen = [], set()
    nev = 2 * model.n_mesh
    for _ in range(4000):
        y = np.concatenate([rng.normal(0.0, 1.5 * b, model.n),
                            rng.normal(0.0, 2 * np.pi * b, model.n)])
        mode = kernel_mode(args, tau, y, model.n_mesh)
        h = kernel_events(args, tau, y, mode, nev)
        live = np.repeat(model.arrays.b > 0, 2)
        if np.min(np.abs(h[live])) < MARGIN * b:
            continue
        key = tuple(mode)
        if key in seen and len(out) < count // 2:
            continue
        seen.add(key)
        out.append((y, mode))
        if len(out) == count:
            break
    assert len(out) == count
    return out


def reference_reduced_rhs(model, y, mode):
    """Reduced field from the numpy reference: z_f from the static balance of its rows."""
    f, T, tau = RUN
    case = model.case
    n = model.n
    free = model.lin.free
    slow = free[model.state_index]
    fast = free[list(model.condensed_indices)]
    q = np.zeros(3 * case.planets + 9)
    q[free] = model.equilibrium.q
    q[slow] += y[:n]
    v = np.zeros_like(q)
    v[slow] = y[n:] * f
    C = R.expand_damping(case, free, model.damping)
    contact = np.asarray(mode)
    t = tau / f
    v_f_free = v.copy()          # the condensed rows balance without damping forces
    a = R.reference_acceleration(case, np.zeros_like(C), t, q, np.zeros_like(v_f_free), f, T, contact)
    Jq, _ = R.reference_jacobian(case, np.zeros_like(C), t, q, np.zeros_like(v), f, T, contact)
    q[fast] -= np.linalg.solve(Jq[np.ix_(fast, fast)], a[fast])
    a_after = R.reference_acceleration(case, np.zeros_like(C), t, q, np.zeros_like(v), f, T, contact)
    assert np.max(np.abs(a_after[fast])) <= 1e-9 * np.max(np.abs(a[fast])) + 1e-300
    acc = R.reference_acceleration(case, C, t, q, v, f, T, contact)
    return np.concatenate([y[n:], acc[slow] / f**2]), q[fast] - model.equilibrium.q[list(model.condensed_indices)]


@pytest.mark.parametrize("name", list(CASES))
def test_condensed_field_matches_the_reference(name):
    model = model_of(name)
    f, T, tau = RUN
    args = model.args(f, T)
    n = model.n
    for y, mode in states(model, 6, seed=1):
        rhs = kernel_rhs(args, tau, y, mode)
        ref, zf = reference_reduced_rhs(model, y, mode)
        np.testing.assert_array_equal(rhs[:n], y[n:])
        scale = np.max(np.abs(ref[n:]))
        assert np.max(np.abs(rhs[n:] - ref[n:])) <= RHS_RTOL * scale, (name, tuple(mode))


@pytest.mark.parametrize("name", list(CASES))
def test_condensed_jacobian_matches_finite_differences(name):
    model = model_of(name)
    f, T, tau = RUN
    args = model.args(f, T)
    n = model.n
    b = float(np.max(model.arrays.b))
    steps = np.concatenate([np.full(n, 1e-4 * b), np.full(n, 1e-4 * 2 * np.pi * b)])
    for y, mode in states(model, 4, seed=2):
        J = np.empty((2 * n, 2 * n))
        gk.gear_jacobian(float(tau), y, mode, args, J)
        J_fd = np.empty_like(J)
        for j in range(2 * n):
            e = np.zeros(2 * n)
            e[j] = steps[j]
            J_fd[:, j] = (kernel_rhs(args, tau, y + e, mode)
                          - kernel_rhs(args, tau, y - e, mode)) / (2 * steps[j])
        for rows, cols in ((slice(n, None), slice(None, n)), (slice(n, None), slice(n, None))):
            scale = np.max(np.abs(J_fd[rows, cols]))
            if scale > 0:
                assert np.max(np.abs(J[rows, cols] - J_fd[rows, cols])) <= FD_RTOL * scale
        np.testing.assert_array_equal(J[:n, n:], np.eye(n))


@pytest.mark.parametrize("name", list(CASES))
def test_condensed_event_gradient_matches_finite_differences(name):
    model = model_of(name)
    f, T, tau = RUN
    args = model.args(f, T)
    b = model.arrays.b
    nev = 2 * model.n_mesh
    hy, ht = 1e-4 * float(np.max(b)), 1e-6
    for y, mode in states(model, 3, seed=3):
        n2 = y.size
        grad = np.empty(n2 + 1)
        for i in range(nev):
            if b[i // 2] == 0.0:
                continue
            gk.gear_event_grad(i, float(tau), y, mode, args, grad)
            fd = np.empty(n2 + 1)
            for j in range(n2):
                e = np.zeros(n2)
                e[j] = hy
                fd[j] = (kernel_events(args, tau, y + e, mode, nev)[i]
                         - kernel_events(args, tau, y - e, mode, nev)[i]) / (2 * hy)
            fd[n2] = (kernel_events(args, tau + ht, y, mode, nev)[i]
                      - kernel_events(args, tau - ht, y, mode, nev)[i]) / (2 * ht)
            assert np.max(np.abs(grad[:n2] - fd[:n2])) <= FD_RTOL * np.max(np.abs(fd[:n2]))
            assert abs(grad[n2] - fd[n2]) <= 1e-5 * max(abs(fd[n2]), 1e-3 * float(np.max(b)))


@pytest.mark.parametrize("name", list(CASES))
def test_condensed_contact_state_is_self_consistent(name):
    """The contact state from the state agrees with the signs of the events it implies."""
    model = model_of(name)
    f, T, tau = RUN
    args = model.args(f, T)
    nev = 2 * model.n_mesh
    for y, mode in states(model, 6, seed=4):
        h = kernel_events(args, tau, y, mode, nev)
        for m in range(model.n_mesh):
            if model.arrays.b[m] == 0.0:
                continue
            want = 1 if h[2 * m] >= 0 else (-1 if h[2 * m + 1] < 0 else 0)
            assert mode[m] == want


def test_the_field_is_continuous_across_a_contact_change():
    """On the switching surface D = b both contact states give the same z_f and field."""
    model = model_of("ring-rotation")
    f, T, tau = RUN
    args = model.args(f, T)
    nev = 2 * model.n_mesh
    y, mode = states(model, 1, seed=5)[0]
    m = int(np.flatnonzero(mode == 1)[0]) if np.any(mode == 1) else None
    assert m is not None
    # move along the event gradient onto h_2m = 0 (h is affine in y within the state)
    grad = np.empty(y.size + 1)
    gk.gear_event_grad(2 * m, float(tau), y, mode, args, grad)
    h = kernel_events(args, tau, y, mode, nev)[2 * m]
    g = grad[:y.size]
    y0 = y - h * g / (g @ g)
    assert abs(kernel_events(args, tau, y0, mode, nev)[2 * m]) <= 1e-9 * float(np.max(model.arrays.b))
    other = mode.copy()
    other[m] = 0
    assert abs(kernel_events(args, tau, y0, other, nev)[2 * m]) <= 1e-9 * float(np.max(model.arrays.b))
    a, c = kernel_rhs(args, tau, y0, mode), kernel_rhs(args, tau, y0, other)
    if model.arrays.cswitch[m] == 0.0:
        assert np.max(np.abs(a - c)) <= 1e-7 * np.max(np.abs(a))


@pytest.mark.parametrize("condensed", [False, True])
def test_run_time_branching_kernels_agree_with_the_kind_kernels(condensed):
    """gear_rhs / gear_jacobian (both kinds compiled, chosen at run time) = the kind's kernels.

    The integrator receives the kind's kernels (:func:`gearbif.kernels.gear.kernels_for`);
    generic callers and scipy get the branching ones. Same bodies, so agreement to
    round-off (fastmath may reorder sums differently in the two compilations).
    """
    model = model_of("ring-rotation") if condensed else build_model(
        load_case("masoumi2015-translational"))
    assert (gk.kernels_for(model.args(*RUN[:2])) is gk.CONDENSED) == condensed
    f, T, tau = RUN
    args = model.args(f, T)
    for y, mode in states(model, 4, seed=91):
        f_kind, J_kind = kernel_rhs(args, tau, y, mode), kernel_jac(args, tau, y, mode)
        f_any, J_any = dispatched(args, tau, y, mode)
        np.testing.assert_allclose(f_any, f_kind, rtol=1e-12, atol=1e-12 * np.max(np.abs(f_kind)))
        np.testing.assert_allclose(J_any, J_kind, rtol=1e-12, atol=1e-12 * np.max(np.abs(J_kind)))


def _full_model(name):
    key = name + ":full"
    if key not in MODELS:
        case = load_case(name) if name == "masoumi2015-rotational" else CASES[name][0]
        MODELS[key] = build_model(case)
    return MODELS[key]


@pytest.mark.parametrize("name, kind", [(name, kind) for name in CASES
                                        for kind in ("full", "condensed")]
                         + [("masoumi2015-rotational", "full")])
def test_one_column_jacobian_product_matches_the_dense_jacobian(name, kind):
    """The one-column path of the Jacobian product (a Lyapunov verdict's tangent
    vector) gives the columns of J V from the many-column path, in every
    contact state: drive side, separated and back side, with switched mesh
    damping in the user case; on both paper cases."""
    model = model_of(name) if kind == "condensed" else _full_model(name)
    f, T, tau = RUN
    args = model.args(f, T)
    kernels = gk.kernels_for(args)
    rng = np.random.default_rng(5)
    modes_seen = set()
    for y, mode in states(model, 6, seed=3):
        modes_seen.update(int(s) for s in mode)
        V = rng.standard_normal((y.size, 3))
        JV = np.empty_like(V)
        kernels.jvp(float(tau), y, mode, args, V, JV)
        scale = np.max(np.abs(JV), axis=0)
        for j in range(3):
            Vj = np.ascontiguousarray(V[:, j:j + 1])
            col = np.empty((y.size, 1))
            kernels.jvp_one(float(tau), y, mode, args, Vj, col)
            assert np.max(np.abs(col[:, 0] - JV[:, j])) <= 1e-13 * scale[j], (name, kind, j)
            dispatched_col = np.empty((y.size, 1))
            gk.gear_jvp(float(tau), y, mode, args, Vj, dispatched_col)   # the same kernel
            np.testing.assert_array_equal(dispatched_col, col)
        np.testing.assert_allclose(kernel_jac(args, tau, y, mode) @ V, JV, rtol=0,
                                   atol=1e-13 * float(np.max(scale)))
    assert modes_seen == {-1, 0, 1}



@pytest.mark.parametrize("name", ["ring-rotation", "three-supports"])
def test_the_condensation_scratch_lies_after_the_full_kernels_region(name):
    """The field of the full coordinates (called by the condensed kernels on the expanded
    state, which lies in the condensation's scratch) keeps its mesh forces and
    stiffnesses in ``work`` before that scratch, and the scratch ends within the buffer."""
    from gearbif.kernels.arrays import condensation_scratch_size, full_scratch_size
    from gearbif.kernels.gear_condense import base_offset

    model = model_of(name)
    G, _, work = model.args(*RUN[:2])
    nh = max(G.kc.shape[1], G.ec.shape[1])
    n_mesh = G.kbar.shape[0]
    base = base_offset(G, nh)
    assert base == full_scratch_size(nh, model.n, n_mesh)
    assert base >= 2 * nh + 2 * n_mesh and base >= 2 * nh + 2 * model.n + 1
    scratch = condensation_scratch_size(model.lin.n, model.n, len(model.condensed_indices))
    assert scratch > 0 and work.size >= base + scratch


def test_the_full_kernels_region_holds_the_larger_of_its_two_uses():
    """A Jacobian product's row on 2 ns + 1 columns, or two floats per mesh: more meshes
    than slow coordinates must not let the field's mesh values run into what follows."""
    from gearbif.kernels.arrays import full_scratch_size

    assert full_scratch_size(5, 18, 6) == 10 + 37
    assert full_scratch_size(5, 2, 6) == 10 + 12
