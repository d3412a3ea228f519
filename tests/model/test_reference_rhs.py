"""The numba gear kernels against the independent numpy reference (paper Eqs. 1-8).

Kernel conventions (``kernels/gear.py``): time tau = f_m t, state
y = [z, dz/dtau] with z = q - q_ref on the free coordinates, so
dz/dtau = v / f_m and d^2z/dtau^2 = q'' / f_m^2. The reference
(``model/reference.py``) works in full coordinates, SI time and absolute q.

States are constructed per contact pattern by linear programming on the
reference's own mesh deflections (drive side D >= b, separated |D| < b, back
side D <= -b, with a margin), then checked with ``gear_mode_from_state``.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import linprog

from gearbif.kernels import gear as gk
from gearbif.model import reference as R
from gearbif.model.case import Body, Case, CaseWarning, Damping, Mesh
from gearbif.model.casefile import load_case, validate_case
from gearbif.model.gear_model import build_model

from kernel_calls import kernel_mode, kernel_rhs, kernel_jac  # noqa: E402

RHS_RTOL = 1e-12
JAC_RTOL = 1e-12
FD_RTOL = 1e-6
MARGIN = 0.2           # contact-state margin, fraction of the half backlash

# the random user cases do not fit their radii to their pressure angles (on purpose: the
# reference must agree for any geometry), which the case reader warns about
pytestmark = pytest.mark.filterwarnings("ignore::gearbif.model.case.CaseWarning")


# --------------------------------------------------------------------------- cases
def random_user_case(linear_ring: bool = False) -> Case:
    """N = 4, unequal angles, phases, transmission error, switched mesh dampers, Rayleigh."""
    rng = np.random.default_rng(20150807)
    u = rng.uniform

    def body(mass, i_r2, radius, k, kt, c, ct):
        return Body(mass=u(*mass), inertia_over_r2=u(*i_r2), radius=u(*radius),
                    bearing_stiffness=u(*k), torsional_stiffness=kt, bearing_damping=c,
                    torsional_damping=ct)

    def mesh(alpha, kbar, harmonics, te_harmonics, b, c):
        return Mesh(pressure_angle_deg=u(*alpha), mean_stiffness=kbar,
                    cos=tuple(rng.normal(0, 0.05 * kbar, harmonics)),
                    sin=tuple(rng.normal(0, 0.05 * kbar, harmonics)),
                    half_backlash=b, phase=tuple(u(0, 1, 4)), damping=c,
                    error_mean=u(-2e-5, 2e-5), error_cos=tuple(rng.normal(0, 1e-5, te_harmonics)),
                    error_sin=tuple(rng.normal(0, 1e-5, te_harmonics)))

    case = Case(
        name="random-user-n4",
        planets=4,
        sun=body((1, 3), (1, 3), (0.03, 0.04), (1e9, 3e9), 0.0, 150.0, 2.0),
        ring=body((2, 5), (2, 6), (0.12, 0.14), (5e9, 2e10), 1e9, 300.0, 5.0),
        carrier=body((10, 20), (15, 30), (0.085, 0.095), (1e9, 4e9), 5e8, 200.0, 3.0),
        planet=body((1, 2), (1.5, 3), (0.04, 0.05), (1e9, 3e9), 0.0, 100.0, 0.0),
        sun_planet=mesh((22, 26), 5.5e8, 3, 4, 2.5e-4, 900.0),
        ring_planet=mesh((19, 22), 8.0e8, 2, 4, 0.0 if linear_ring else 3.5e-4, 1300.0),
        damping=Damping(kind="rayleigh", rayleigh_alpha=15.0, rayleigh_beta=2e-7,
                        mesh_damping="contact"),
        sun_torque=700.0,
        planet_angles_deg=(0.0, 83.0, 187.5, 268.0),
        locked=("ring.theta",),
    )
    with warnings.catch_warnings():   # built at collection too, outside pytestmark's filter
        warnings.simplefilter("ignore", CaseWarning)
        return validate_case(case)


def _cases():
    return {
        "translational": load_case("masoumi2015-translational"),
        "rotational": load_case("masoumi2015-rotational"),
        "user": random_user_case(),
        "user-linear-ring": random_user_case(linear_ring=True),
    }


CASES = _cases()
MODELS: dict = {}


def model_of(name):
    if name not in MODELS:
        MODELS[name] = build_model(CASES[name])
    return MODELS[name]


# mesh frequency [Hz], torque [N m] (different from the reference torque), kernel time tau
RUN = {"translational": (1700.0, 900.0, 0.37), "rotational": (2300.0, 1300.0, 0.81),
       "user": (1234.5, 520.0, 3.613), "user-linear-ring": (987.0, 800.0, 0.142)}


def patterns(name, nm):
    """Contact patterns to test: uniform drive/separated/back and mixed ones."""
    N = nm // 2
    if name == "rotational":
        # 4 free coordinates for 6 meshes: Delta_rn = -u_n fixes u_n, one u_s is left,
        # so the sun-planet states mirror the ring-planet ones (u_s = 0)
        return [[1] * nm, [0] * nm, [-1] * nm, [-1, 0, 1, 1, 0, -1]]
    if name == "user-linear-ring":
        return [[1] * N + [1] * N, [0] * N + [1] * N, [-1] * N + [1] * N,
                [1, 0, -1, 0] + [1] * N]
    rng = np.random.default_rng(nm)
    out = [[1] * nm, [0] * nm, [-1] * nm]
    out += [list(rng.permutation(np.resize([1, 0, -1], nm))) for _ in range(2)]
    return out


# --------------------------------------------------------------------------- helpers
def full(model, z_free, base):
    q = np.zeros(3 * model.case.planets + 9)
    q[model.lin.free] = z_free + base
    return q


def state_for(model, pattern, f, tau, seed):
    """Kernel state y whose meshes are in ``pattern`` (LP on the reference deflections)."""
    case = model.case
    n = model.n
    free = model.lin.free
    t = tau / f
    W = R.mesh_deflection_gradients(case)[:, free]
    q_ref = full(model, np.zeros(n), model.equilibrium.q)
    D0 = R.mesh_deflections(case, q_ref) - R.transmission_error(case, t, f)
    b = np.array([case.sun_planet.half_backlash] * case.planets
                 + [case.ring_planet.half_backlash] * case.planets)
    scale = float(np.max(b))
    A, ub = [], []
    for m, s in enumerate(pattern):
        if b[m] == 0.0:
            assert s == 1, "linear meshes are always in contact"
            continue
        lo, hi = b[m] * (1 + MARGIN), b[m] * (1 - MARGIN)
        if s == 1:        # D0 + W z >= lo
            A.append(-W[m]); ub.append(D0[m] - lo)
        elif s == -1:     # D0 + W z <= -lo
            A.append(W[m]); ub.append(-lo - D0[m])
        else:             # |D0 + W z| <= hi
            A.append(W[m]); ub.append(hi - D0[m])
            A.append(-W[m]); ub.append(hi + D0[m])
    rng = np.random.default_rng(seed)
    vertices = []
    for _ in range(3):  # the mean of three random vertices is an interior-ish feasible point
        res = linprog(rng.normal(size=n), A_ub=np.array(A), b_ub=np.array(ub),
                      bounds=[(-5 * scale, 5 * scale)] * n, method="highs")
        assert res.status == 0, f"pattern {pattern} infeasible: {res.message}"
        vertices.append(res.x)
    z = np.mean(vertices, axis=0)
    zdot = rng.normal(0.0, 2 * np.pi * scale, n)
    return np.concatenate([z, zdot])


def reference_kernel_form(model, f, T, tau, y, contact=None):
    """(rhs, Jacobian) of the reference mapped to the kernel's state and time."""
    n = model.n
    free = model.lin.free
    q = full(model, y[:n], model.equilibrium.q)
    v = full(model, y[n:] * f, 0.0)
    C = R.expand_damping(model.case, free, model.damping)
    a = R.reference_acceleration(model.case, C, tau / f, q, v, f, T, contact)
    Jq, Jv = R.reference_jacobian(model.case, C, tau / f, q, v, f, T, contact)
    rhs = np.concatenate([y[n:], a[free] / f**2])
    J = np.zeros((2 * n, 2 * n))
    J[:n, n:] = np.eye(n)
    J[n:, :n] = Jq[np.ix_(free, free)] / f**2
    J[n:, n:] = Jv[np.ix_(free, free)] / f
    return rhs, J


def rel_err(a, b):
    """max |a - b| / max |b| (b the reference)."""
    scale = np.max(np.abs(b))
    return float(np.max(np.abs(a - b)) / scale) if scale > 0 else float(np.max(np.abs(a)))


def block_errors(J, J_ref, n):
    """Relative errors of the (acceleration, displacement) and (acceleration, velocity) blocks."""
    out = {"dzdd_dz": rel_err(J[n:, :n], J_ref[n:, :n]),
           "dz_dzd": rel_err(J[:n, n:], J_ref[:n, n:])}
    if np.any(J_ref[n:, n:] != 0):
        out["dzdd_dzd"] = rel_err(J[n:, n:], J_ref[n:, n:])
    assert np.all(J[:n, :n] == 0.0) and np.all(J_ref[:n, :n] == 0.0)
    return out


def all_states():
    for name in CASES:
        nm = 2 * CASES[name].planets
        for p, pattern in enumerate(patterns(name, nm)):
            yield pytest.param(name, p, pattern, id=f"{name}-{''.join('+0-'[1 - s] for s in pattern)}")


# --------------------------------------------------------------------------- tests
@pytest.mark.parametrize("name", list(CASES))
def test_mesh_order_and_sizes(name):
    model = model_of(name)
    assert model.mesh_names == R.reference_mesh_names(model.case)
    np.testing.assert_array_equal(R.reference_mass_vector(model.case)[model.lin.free],
                                  model.lin.mass)


@pytest.mark.parametrize("name", list(CASES))
def test_every_mesh_visits_every_state(name):
    nm = 2 * CASES[name].planets
    seen = np.array(patterns(name, nm))
    b = np.array([CASES[name].sun_planet.half_backlash] * (nm // 2)
                 + [CASES[name].ring_planet.half_backlash] * (nm // 2))
    for m in range(nm):
        want = {1} if b[m] == 0 else {1, 0, -1}
        assert set(seen[:, m]) == want


@pytest.mark.parametrize("name, p, pattern", list(all_states()))
def test_rhs_and_jacobian_match_reference(name, p, pattern):
    model = model_of(name)
    f, T, tau = RUN[name]
    args = model.args(f, T)
    y = state_for(model, pattern, f, tau, seed=100 + p)
    mode = kernel_mode(args, tau, y, model.n_mesh)
    np.testing.assert_array_equal(mode, pattern)
    q = full(model, y[:model.n], model.equilibrium.q)
    np.testing.assert_array_equal(R.contact_states(model.case, tau / f, q, f), pattern)

    rhs = kernel_rhs(args, tau, y, mode)
    rhs_ref, J_ref = reference_kernel_form(model, f, T, tau, y)
    n = model.n
    np.testing.assert_array_equal(rhs[:n], y[n:])
    assert rel_err(rhs[n:], rhs_ref[n:]) <= RHS_RTOL
    # per coordinate too (each acceleration is a sum of a few terms, no cancellation here)
    per = np.abs(rhs[n:] - rhs_ref[n:]) / np.abs(rhs_ref[n:])
    assert np.max(per) <= RHS_RTOL, (model.dof_names[int(np.argmax(per))], np.max(per))

    J = kernel_jac(args, tau, y, mode)
    for block, err in block_errors(J, J_ref, n).items():
        assert err <= JAC_RTOL, (block, err)


@pytest.mark.parametrize("name, p, pattern", list(all_states()))
def test_jacobian_matches_finite_differences(name, p, pattern):
    model = model_of(name)
    f, T, tau = RUN[name]
    args = model.args(f, T)
    y = state_for(model, pattern, f, tau, seed=200 + p)
    mode = kernel_mode(args, tau, y, model.n_mesh)
    np.testing.assert_array_equal(mode, pattern)
    n = model.n
    scale = max(model.case.sun_planet.half_backlash, model.case.ring_planet.half_backlash)
    steps = np.concatenate([np.full(n, 1e-4 * scale), np.full(n, 1e-4 * 2 * np.pi * scale)])
    J_fd = np.empty((2 * n, 2 * n))
    for j in range(2 * n):
        e = np.zeros(2 * n)
        e[j] = steps[j]
        for yy in (y + e, y - e):   # the step stays inside the contact state
            np.testing.assert_array_equal(kernel_mode(args, tau, yy, model.n_mesh), mode)
        J_fd[:, j] = (kernel_rhs(args, tau, y + e, mode) - kernel_rhs(args, tau, y - e, mode)) / (2 * steps[j])
    J = kernel_jac(args, tau, y, mode)
    for block, err in block_errors(J, J_fd, n).items():
        assert err <= FD_RTOL, (block, err)


@pytest.mark.parametrize("name, p, pattern", list(all_states()))
def test_reference_jacobian_matches_its_finite_differences(name, p, pattern):
    """The hand-derived reference Jacobian against differences of the reference itself."""
    model = model_of(name)
    case = model.case
    f, T, tau = RUN[name]
    y = state_for(model, pattern, f, tau, seed=300 + p)
    n = model.n
    free = model.lin.free
    q = full(model, y[:n], model.equilibrium.q)
    v = full(model, y[n:] * f, 0.0)
    C = R.expand_damping(case, free, model.damping)
    t = tau / f
    Jq, Jv = R.reference_jacobian(case, C, t, q, v, f, T)
    scale = max(case.sun_planet.half_backlash, case.ring_planet.half_backlash)
    for J, x, h in ((Jq, q, 1e-4 * scale), (Jv, v, 1e-4 * 2 * np.pi * f * scale)):
        J_fd = np.zeros_like(J)
        for j in free:
            e = np.zeros_like(x)
            e[j] = h
            if x is q:
                plus = R.reference_acceleration(case, C, t, q + e, v, f, T)
                minus = R.reference_acceleration(case, C, t, q - e, v, f, T)
            else:
                plus = R.reference_acceleration(case, C, t, q, v + e, f, T)
                minus = R.reference_acceleration(case, C, t, q, v - e, f, T)
            J_fd[:, j] = (plus - minus) / (2 * h)
        assert rel_err(J[np.ix_(free, free)], J_fd[np.ix_(free, free)]) <= FD_RTOL
    # elastic forces derive from a potential: M dq''/dq is symmetric
    MJ = R.reference_mass_vector(case)[:, None] * Jq
    assert np.max(np.abs(MJ - MJ.T)) <= 1e-12 * np.max(np.abs(MJ))


def test_explicit_contact_overrides_state():
    """A given contact state is used as is (here: separated where the deflection says drive)."""
    model = model_of("user")
    f, T, tau = RUN["user"]
    nm = model.n_mesh
    y = state_for(model, [1] * nm, f, tau, seed=7)
    forced = np.array([0, 1, -1, 0, 1, 0, 1, -1])
    args = model.args(f, T)
    rhs = kernel_rhs(args, tau, y, forced)
    rhs_ref, J_ref = reference_kernel_form(model, f, T, tau, y, contact=forced)
    assert rel_err(rhs[model.n:], rhs_ref[model.n:]) <= RHS_RTOL
    for block, err in block_errors(kernel_jac(args, tau, y, forced), J_ref, model.n).items():
        assert err <= JAC_RTOL, (block, err)
    drive_ref, _ = reference_kernel_form(model, f, T, tau, y)
    assert rel_err(rhs_ref[model.n:], drive_ref[model.n:]) > 1e-3   # the override matters


@pytest.mark.parametrize("name", list(CASES))
def test_static_equilibrium_is_a_rest_point_of_the_reference(name):
    """With the mean stiffness only (no harmonics, constant error), q_ref is at rest."""
    base = CASES[name]
    no_harmonics = dict(cos=(), sin=(), error_cos=(), error_sin=())
    flat = base.with_(sun_planet=replace(base.sun_planet, **no_harmonics),
                      ring_planet=replace(base.ring_planet, **no_harmonics))
    model = build_model(flat)
    q = full(model, np.zeros(model.n), model.equilibrium.q)
    C = R.expand_damping(flat, model.lin.free, model.damping)
    F = R.reference_forces(flat, C, 0.123, q, np.zeros_like(q), 1000.0, flat.sun_torque)
    scale = abs(flat.sun_torque) / flat.sun.radius
    assert np.max(np.abs(F)) <= 1e-9 * scale
    np.testing.assert_array_equal(R.contact_states(flat, 0.123, q, 1000.0), model.equilibrium.contact)


@pytest.mark.parametrize("name, p, pattern", [s for s in all_states() if s.values[1] < 3])
def test_event_gradient_matches_finite_differences(name, p, pattern):
    model = model_of(name)
    f, T, tau = RUN[name]
    args = model.args(f, T)
    y = state_for(model, pattern, f, tau, seed=400 + p)
    mode = kernel_mode(args, tau, y, model.n_mesh)
    n2 = y.size
    nev = 2 * model.n_mesh

    def events(t, yy):
        out = np.empty(nev)
        gk.kernels_for(args).events(float(t), np.ascontiguousarray(yy), mode, args, out)
        return out

    h0 = events(tau, y)
    b = model.arrays.b
    for m in range(model.n_mesh):
        if b[m] > 0:   # D - b and D + b: the kernel's events match the reference deflection
            q = full(model, y[:model.n], model.equilibrium.q)
            D = (R.mesh_deflections(model.case, q) - R.transmission_error(model.case, tau / f, f))[m]
            assert abs(h0[2 * m] - (D - b[m])) <= 1e-12 * abs(D) + 1e-18
            assert abs(h0[2 * m + 1] - (D + b[m])) <= 1e-12 * abs(D) + 1e-18
    scale = float(np.max(b))
    hy, ht = 1e-4 * scale, 1e-6
    grad = np.empty(n2 + 1)
    for i in range(nev):
        if b[i // 2] == 0.0:
            continue   # linear meshes: constant event functions that never fire
        gk.kernels_for(args).event_grad(i, float(tau), np.ascontiguousarray(y), mode, args, grad)
        fd = np.empty(n2 + 1)
        for j in range(n2):
            e = np.zeros(n2)
            e[j] = hy
            fd[j] = (events(tau, y + e)[i] - events(tau, y - e)[i]) / (2 * hy)
        fd[n2] = (events(tau + ht, y)[i] - events(tau - ht, y)[i]) / (2 * ht)
        assert rel_err(grad[:n2], fd[:n2]) <= FD_RTOL
        dt_scale = max(abs(fd[n2]), 1e-12 * scale)
        assert abs(grad[n2] - fd[n2]) <= FD_RTOL * dt_scale + 1e-9 * scale
        if model.arrays.ec.shape[1] > 0 and name.startswith("user"):
            assert abs(fd[n2]) > 1e-3 * scale   # the transmission error does move the event


@pytest.mark.parametrize("mesh_damping", ["always", "contact"])
def test_damping_matrices_by_hand(mesh_damping):
    """C = C_bearing + alpha M + beta K_b + (beta k-bar + c_mesh) a a^T (switched when "contact")."""
    base = random_user_case()
    alpha, beta = 15.0, 2e-7
    case = base.with_(damping=Damping(kind="rayleigh", rayleigh_alpha=alpha, rayleigh_beta=beta,
                                      mesh_damping=mesh_damping))
    model = build_model(case)
    N = case.planets
    zero = np.zeros(3 * N + 9)
    Z = np.zeros((zero.size, zero.size))
    separated = np.zeros(2 * N, dtype=int)
    M = R.reference_mass_vector(case)

    def bearing_matrix(c):   # -M dq''/dq with every mesh separated: the bearing springs only
        return -(M[:, None] * R.reference_jacobian(c, Z, 0.0, zero, zero, 1000.0, 0.0, separated)[0])

    as_dampers = {b: replace(getattr(case, b), bearing_stiffness=getattr(case, b).bearing_damping,
                             torsional_stiffness=getattr(case, b).torsional_damping)
                  for b in ("sun", "ring", "carrier", "planet")}
    Kb, Cb = bearing_matrix(case), bearing_matrix(case.with_(**as_dampers))
    A = R.mesh_deflection_gradients(case)
    kbar = np.repeat([case.sun_planet.mean_stiffness, case.ring_planet.mean_stiffness], N)
    c_mesh = np.repeat([case.sun_planet.damping, case.ring_planet.damping], N)
    mesh_part = (A.T * (beta * kbar + c_mesh)) @ A
    expected = Cb + alpha * np.diag(M) + beta * Kb + (mesh_part if mesh_damping == "always" else 0.0)
    free = model.lin.free
    expected = expected[np.ix_(free, free)]
    assert np.max(np.abs(model.damping - expected)) <= 1e-12 * np.max(np.abs(expected))
    switched = beta * kbar + c_mesh if mesh_damping == "contact" else np.zeros(2 * N)
    np.testing.assert_allclose(model.damping_switch, switched, rtol=1e-14)
    np.testing.assert_allclose(R.switched_mesh_dampers(case), switched, rtol=1e-14)
