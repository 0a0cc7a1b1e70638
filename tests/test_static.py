"""Static contact equilibrium (MODEL.md sections 4 and 6) against independent facts."""

import math

import numpy as np
import pytest

from casadi_tyre import ModalBasis, ModelDomainError, ParameterError, Road, SolverError, Tyre, load_parameters
from casadi_tyre.model import TyreModel
from casadi_tyre.solvers.static import StaticOptions, StaticSolver

import casadi as ca


@pytest.fixture(scope="module")
def linear():
    return Tyre(sidewall="linear")


@pytest.fixture(scope="module")
def string():
    return Tyre(sidewall="string")


@pytest.fixture(scope="module")
def linear_1k():
    return Tyre(sidewall="linear", modes=1000.0)


def by_node(result):
    c = result.contact
    return {int(n): (x, fx, fy) for n, x, fx, fy in zip(c.node, c.x_m, c.force_x_N, c.force_y_N)}


def in_contact_profile(result):
    c = result.contact
    m = c.in_contact
    return c.x_m[m], c.pressure_vertical_Pa[m], c.pressure_horizontal_Pa[m]


# --- balance and complementarity -------------------------------------------------------------------

@pytest.mark.parametrize("sidewall", ["linear", "string"])
@pytest.mark.parametrize("mu", [0.0, 1.0])
def test_contact_forces_balance_the_wheel_force(sidewall, mu, linear, string):
    result = (linear if sidewall == "linear" else string).solve_static(0.03, mu=mu)
    contact = np.array([result.horizontal_force_N, result.vertical_load_N])
    assert np.abs(result.wheel_force_N - contact).max() <= 1e-6 * result.vertical_load_N
    assert result.solver.status == "Solve_Succeeded"


@pytest.mark.parametrize("mu", [0.0, 0.1, 1.0])
def test_complementarity_at_the_solution(linear_1k, mu):
    result = linear_1k.solve_static(0.03, mu=mu)
    c = result.contact
    peak = c.force_y_N.max()
    assert c.gap_m.min() >= -1e-9  # no penetration
    assert c.force_y_N.min() >= -1e-9 * peak  # no tensile contact force
    assert np.all(np.abs(c.force_x_N) <= mu * c.force_y_N + 1e-9 * peak)  # inside the friction cone
    free = ~c.in_contact
    assert np.abs(c.force_y_N[free]).max() <= 1e-6 and np.abs(c.force_x_N[free]).max() <= 1e-6
    assert np.abs(c.gap_m * c.force_y_N).max() <= 1e-9  # 0 <= gap _|_ F_y >= 0
    if mu == 0:
        assert np.abs(c.force_x_N).max() <= 1e-9 * peak
        return
    stick, slip = c.state == "stick", c.state == "slip"
    assert stick.sum() + slip.sum() == c.in_contact.sum() and stick.sum() > 0
    assert np.abs(c.slip_m[stick]).max() <= 1e-10  # stick: did not move in the last increment
    if mu == 0.1:
        assert slip.sum() >= 2  # the edges slip at low friction
        cone = mu * c.force_y_N[slip]
        assert np.allclose(np.abs(c.force_x_N[slip]), cone, rtol=1e-9, atol=1e-9 * peak)
        # slip opposes the friction force: the road pushes back against the sliding direction
        assert np.all(np.sign(c.slip_m[slip]) == -np.sign(c.force_x_N[slip]))


@pytest.mark.parametrize("mu", [0.0, 1.0])
def test_symmetric_load_case_gives_symmetric_pressures(linear, mu):
    result = linear.solve_static(0.03, mu=mu)
    nodes = by_node(result)
    n = result.params.n_nodes
    peak_y = max(v[2] for v in nodes.values())
    peak_x = max(abs(v[1]) for v in nodes.values())
    for node, (x, fx, fy) in nodes.items():
        mirror = nodes[(-node) % n]
        assert abs(x + mirror[0]) <= 1e-9
        assert abs(fy - mirror[2]) <= 1e-6 * peak_y  # vertical pressure even in x
        assert abs(fx + mirror[1]) <= 1e-6 * max(peak_x, peak_y)  # horizontal pressure odd in x


# --- the paper's shapes (MODEL.md 8) -----------------------------------------------------------------

def test_linear_sidewall_parabolic_at_10mm_flat_topped_at_50mm(linear):
    x, p, _ = in_contact_profile(linear.solve_static(0.01, mu=0.0))
    L = x.max() - x.min()
    assert np.all(np.interp([-L / 4, L / 4], x, p) < 0.90 * p.max())
    x, p, _ = in_contact_profile(linear.solve_static(0.05, mu=0.0))
    L = x.max() - x.min()
    assert p[np.abs(x) <= L / 4].min() >= 0.95 * p.max()


def test_string_sidewall_central_dip_deepens(string):
    dips = []
    for d in (0.03, 0.04, 0.05):
        x, p, _ = in_contact_profile(string.solve_static(d, mu=0.0))
        dips.append(np.interp(0.0, x, p) / p.max())
    assert dips[-1] <= 0.95
    assert dips[0] > dips[1] > dips[2]


def test_string_softer_than_linear(linear, string):
    for d in (0.02, 0.03, 0.04, 0.05):
        assert string.solve_static(d, mu=0.0).vertical_load_N < linear.solve_static(d, mu=0.0).vertical_load_N


def test_tread_shear_points_to_the_contact_centre(linear):
    """mu = 1. The tread tips of the flattening belt move towards the centre (the rotation of the belt
    normal, l_tread*beta, beats the inextensible stretch of the belt), the road holds them back: the
    road's friction on the tyre (p_x of MODEL.md 4) points outwards and the tread's shear on the road,
    -p_x, points towards the contact centre, as the paper's horizontal pressure."""
    x, p_v, p_x = in_contact_profile(linear.solve_static(0.03, mu=1.0))
    shear_on_road = -p_x
    peak = np.abs(p_x).max()
    assert np.all(shear_on_road[x < -0.1 * x.max()] > 0) and np.all(shear_on_road[x > 0.1 * x.max()] < 0)
    assert abs(np.interp(0.0, x, p_x)) <= 0.02 * peak  # negligible at the centre
    edge = np.argmax(x)
    assert abs(p_x[edge]) <= 0.1 * peak  # falls to zero at the contact ends
    assert np.abs(p_x).argmax() not in (0, len(x) - 1)


# --- modal convergence ---------------------------------------------------------------------------------

def test_vertical_load_converges_with_cut_off(linear):
    complete = linear.solve_static(0.03, mu=0.0).vertical_load_N
    errors = [abs(Tyre(modes=f).solve_static(0.03, mu=0.0).vertical_load_N / complete - 1)
              for f in (100.0, 200.0, 400.0, 1000.0)]
    assert errors[-1] <= 0.005
    assert errors[0] > errors[1] > errors[2] > errors[3]


def test_condensation_is_exact(linear_1k):
    """Linear sidewall: the ring condensed onto the contact window equals the all-modes NLP."""
    # mu = 1: both stop the friction fixed point at its tolerance (touch-down points to 1e-8 m)
    for mu, tol in ((0.0, 1e-8), (1.0, 1e-6)):
        a = linear_1k.static_solver().solve(0.03, mu=mu)
        b = linear_1k.static_solver(condense=False).solve(0.03, mu=mu)
        assert np.abs(a.contact.force_y_N - b.contact.force_y_N).max() <= tol * a.contact.force_y_N.max()
        assert np.abs(a.eta - b.eta).max() <= tol * np.abs(a.eta).max()


def test_friction_path_converges_with_increments(linear_1k):
    """Second-order touch-down interpolation: the default increments are within 3 % of a 4x finer path."""
    def horizontal(result):
        return dict(zip(result.contact.node, result.contact.pressure_horizontal_Pa))
    coarse = linear_1k.solve_static(0.03, mu=1.0, increments=6)
    default = linear_1k.solve_static(0.03, mu=1.0)
    fine = linear_1k.solve_static(0.03, mu=1.0, increments=4 * default.solver.increments)
    ref, peak = horizontal(fine), fine.peak_pressure_horizontal_Pa
    err = [max(abs(v - ref[k]) for k, v in horizontal(r).items() if k in ref) / peak for r in (coarse, default)]
    assert err[1] < err[0] and err[1] <= 0.03
    assert abs(default.vertical_load_N / fine.vertical_load_N - 1) <= 1e-4


# --- independent small-displacement solution -------------------------------------------------------------

def small_displacement_contact(params, deflection, basis):
    """Frictionless contact of the linear modal ring with a thin tread, written independently of the
    library's CasADi model: linearised node kinematics, vertical contact forces (frictionless, flat
    road), tread as a vertical spring k_eff = k_r k_t / (k_r sin^2 theta + k_t cos^2 theta), solved as
    a linear complementarity problem by an active-set iteration."""
    R, l, n = params.R, params.l_tread, params.n_nodes
    th = basis.theta
    area = params.b * params.ds
    kr, kt = params.k_tread_r * area, params.k_tread_t * area
    k_eff = kr * kt / (kr * np.sin(th) ** 2 + kt * np.cos(th) ** 2)
    u_r0 = params.P * params.b / (params.K / R**2 + params.k_r)
    road = -(R + u_r0 + l) + deflection
    # vertical force f at node j -> generalised forces (radial, tangential, moment l n x F)
    Qr, Qt, Qb = -np.cos(th), np.sin(th), l * np.sin(th)
    flex = basis.phi_r * Qr[:, None] + basis.phi_t * Qt[:, None] + basis.phi_beta * Qb[:, None]  # n x modes
    modal = flex / basis.stiffness  # eta per unit f_j
    # vertical tip position p_y = -(R+u_r) cos th + u_t sin th - l cos th + l sin th beta (linearised)
    tip_row = -basis.phi_r * np.cos(th)[:, None] + basis.phi_t * np.sin(th)[:, None] \
        + l * np.sin(th)[:, None] * basis.phi_beta
    A = tip_row @ modal.T  # d p_y,i / d f_j
    p0 = -(R + u_r0 + l) * np.cos(th)
    window = np.flatnonzero(np.cos(th) > 0.8)
    active = window[p0[window] < road]
    for _ in range(100):
        f = np.zeros(n)
        M = np.diag(1 / k_eff[active]) + A[np.ix_(active, active)]
        f[active] = np.linalg.solve(M, road - p0[active])
        tip = p0 + A @ f
        new = set(active[f[active] > 0]) | set(window[(tip[window] < road - 1e-12) & (f[window] == 0)])
        if new == set(active):
            return f
        active = np.array(sorted(new))
    raise RuntimeError("active set did not settle")


def test_agrees_with_independent_small_displacement_solution(params):
    thin = params.with_overrides(l_tread=0.5e-3)
    tyre = Tyre(thin, modes=1000.0)
    result = tyre.solve_static(0.01, mu=0.0)
    f = small_displacement_contact(thin, 0.01, tyre.model.basis)
    assert result.vertical_load_N == pytest.approx(f.sum(), rel=0.01)
    ours = dict(zip(result.contact.node, result.contact.force_y_N))
    assert max(abs(ours.get(i, 0.0) - f[i]) for i in range(len(f))) <= 0.01 * f.max()


# --- inflation ---------------------------------------------------------------------------------------

def test_inflated_state(params):
    lin = TyreModel(params, "linear")
    assert lin.inflated.u_r0 == pytest.approx(params.P * params.b / (params.K / params.R**2 + params.k_r), rel=1e-12)
    st = TyreModel(params, "string")
    u0 = st.inflated.u_r0
    # breathing equilibrium: K/R^2 u0 ds = P b ds - F_s (one node, uniform state)
    F_s = st.inflated.string_force
    assert params.K / params.R**2 * u0 * params.ds == pytest.approx(params.P * params.b * params.ds - F_s, rel=1e-9)
    # MODEL.md 7: l_string chosen so that the string's radial stiffness at inflation is ~ k_r ds
    h = 1e-7
    pull = lambda u: -float(st.string(ca.DM([u, 0.0]), st.p)[1][0])  # noqa: E731
    assert (pull(u0 + h) - pull(u0 - h)) / (2 * h) == pytest.approx(params.k_r * params.ds, rel=0.02)


def test_result_reports_inflation_and_breathing(linear, string):
    r = linear.solve_static(0.0, mu=0.0)  # d = 0: first touch (only the barrier force of IPOPT remains)
    assert r.vertical_load_N == pytest.approx(0.0, abs=1e-2) and r.contact_length_m == 0.0
    assert r.breathing_participation_m == pytest.approx(r.inflation.u_r0, rel=1e-9)
    # MODEL.md 8 / Fig. 17: the string's breathing participation turns negative at large deflection
    assert string.solve_static(0.05, mu=0.0).breathing_participation_m < 0 < string.solve_static(0.01, mu=0.0).breathing_participation_m


def test_road_profile_same_interface(params):
    X = ca.SX.sym("X")
    bump = ca.Function("bump", [X], [0.004 * ca.exp(-((X - 0.02) / 0.03) ** 2)])
    tyre = Tyre(params, modes=1000.0, road=Road(bump))
    result = tyre.solve_static(0.02, mu=0.0)
    c = result.contact
    road_y = -(params.R + result.inflation.u_r0 + params.l_tread) + 0.02 + np.asarray(bump(ca.DM(c.x_m).T)).ravel()
    assert np.all(c.y_m - road_y >= -1e-9)
    assert np.abs((c.y_m - road_y)[c.in_contact]).max() <= 1e-9
    # frictionless on a slope: the force is normal to the road, F_x = h'(X) F_y
    slope = np.asarray(Road(bump).slope(ca.DM(c.x_m[c.in_contact]))).ravel()
    assert np.allclose(c.force_x_N[c.in_contact], -slope * c.force_y_N[c.in_contact], atol=1e-8 * c.force_y_N.max())
    flat = Tyre(params, modes=1000.0).solve_static(0.02, mu=0.0)
    assert result.vertical_load_N > flat.vertical_load_N  # the bump adds load
    assert abs(result.horizontal_force_N) > 1.0  # and an asymmetric horizontal reaction


# --- bad input -----------------------------------------------------------------------------------------

@pytest.mark.parametrize("d, fragment", [(-0.001, "deflection = -0.001 m is out of range; valid range is [0, 0.055] m"),
                                          (0.08, "deflection = 0.08 m is out of range"),
                                          (math.nan, "deflection = nan m is out of range")])
def test_bad_deflection(linear_1k, d, fragment):
    with pytest.raises(ParameterError) as err:
        linear_1k.solve_static(d)
    assert fragment in str(err.value)


def test_bad_mu_and_increments(linear_1k):
    with pytest.raises(ParameterError, match="mu = -1.0 is out of range"):
        linear_1k.solve_static(0.01, mu=-1.0)
    with pytest.raises(ParameterError, match="increments = 0 is out of range"):
        linear_1k.solve_static(0.01, mu=1.0, increments=0)


def test_cut_off_below_lowest_mode():
    with pytest.raises(ParameterError, match="f_cut = 50 Hz keeps no mode"):
        Tyre(modes=50.0)


def test_ipopt_failure_is_an_error_with_status(params):
    solver = StaticSolver(TyreModel(params, "linear", 1000.0), StaticOptions(max_iter=2))
    with pytest.raises(SolverError) as err:
        solver.solve(0.03, mu=0.0)
    assert err.value.status == "Maximum_Iterations_Exceeded" and err.value.iterations == 2
    assert "d = 0.03 m" in str(err.value) and err.value.case == "d = 0.03 m"


def test_string_pushed_out_of_its_domain(params):
    """A cleat higher than the sidewall pushes the belt into the rim: a domain error, not NaN."""
    X = ca.SX.sym("X")
    cleat = ca.Function("cleat", [X], [0.2 * ca.exp(-(X / 0.02) ** 2)])
    tyre = Tyre(params, sidewall="string", modes=300.0, road=Road(cleat))
    with pytest.raises((ModelDomainError, SolverError)) as err:
        tyre.solve_static(0.0, mu=0.0)
    assert "string" in str(err.value) or "IPOPT" in str(err.value)


def test_zero_stiffness_mode_is_rejected(params):
    with pytest.raises(ParameterError, match="positive stiffness"):
        Tyre(params.with_overrides(k_theta=0.0), modes=300.0).solve_static(0.01, mu=0.0)


def test_failed_nlp_is_retried_with_the_adaptive_barrier():
    """Reproduction (found by the sweep work): 100 nodes, 600 Hz modes, d = 2 mm, mu = 0: IPOPT's
    monotone barrier stops at its iteration limit; the solver tries the same NLP once more with the
    adaptive barrier, says so in the status, and gets what a solve with the adaptive barrier alone gets."""
    params = load_parameters().with_overrides(n_nodes=100)
    result = Tyre(params, modes=600.0).solve_static(0.002, mu=0.0)
    assert result.solver.status == "Solve_Succeeded (adaptive barrier after Maximum_Iterations_Exceeded)"
    assert result.solver.nlp_solves == 2
    direct = Tyre(params, modes=600.0).static_solver(ipopt={"mu_strategy": "adaptive"}).solve(0.002, mu=0.0)
    assert direct.solver.nlp_solves == 1
    assert result.vertical_load_N == pytest.approx(direct.vertical_load_N, rel=1e-12)


def test_solver_failure_after_the_fallback_names_both(params):
    with pytest.raises(SolverError, match=r"also with the adaptive barrier") as info:
        Tyre(params, modes=1000.0).static_solver(max_iter=2).solve(0.03, mu=0.0)
    assert info.value.status == "Maximum_Iterations_Exceeded" and info.value.iterations == 2
