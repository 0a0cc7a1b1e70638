"""Static contact equilibrium (MODEL.md sections 4 and 6) against independent facts."""

import math

import numpy as np
import pytest

from casadi_tyre import ModelDomainError, ParameterError, Road, SolverError, Tyre, load_parameters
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
    # measured 1.4e-12 (linear), 2.5e-13 (string): the modal equilibrium holds the resultant to round-off
    assert np.abs(result.wheel_force_N - contact).max() <= 5e-12 * result.vertical_load_N
    # mu = 0 on the flat road goes to the structured Newton solver (method "auto"), mu = 1 to the exact path
    assert (result.solver.method, result.solver.status) == (("newton", "Newton_Converged") if mu == 0 else
                                                           ("newton-path", "Path_Converged"))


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
        # measured: 4.2e-16 m, 2.6e-13 and 1.2e-13 of the peaks (the NLP does not break the symmetry)
        assert abs(x + mirror[0]) <= 1e-15
        assert abs(fy - mirror[2]) <= 1e-12 * peak_y  # vertical pressure even in x
        assert abs(fx + mirror[1]) <= 1e-12 * max(peak_x, peak_y)  # horizontal pressure odd in x


# --- the paper's shapes (MODEL.md 8) -----------------------------------------------------------------
# in both kinematics (docs/MODEL.md 10); the exact ones are slow (every modal coordinate in the NLP)

KINEMATICS = ["linear", pytest.param("nonlinear", marks=pytest.mark.slow)]
_EXACT = {}


def tyre_for(sidewall, kinematics, linear, string):
    if kinematics == "linear":
        return linear if sidewall == "linear" else string
    if sidewall not in _EXACT:
        _EXACT[sidewall] = Tyre(sidewall=sidewall, kinematics=kinematics)
    return _EXACT[sidewall]


# centre-half flatness min p / max p over |x| <= L/4 at 50 mm: measured 0.988 (linear kinematics),
# 0.907 (exact: the exact belt's top is less flat; its load is 12.7 % lower at 50 mm). At 10 mm p(+-L/4)/max p
# is 0.835 (linear) and 0.839 (exact).
FLAT_TOP = {"linear": 0.95, "nonlinear": 0.90}


@pytest.mark.parametrize("kinematics", KINEMATICS)
def test_linear_sidewall_parabolic_at_10mm_flat_topped_at_50mm(linear, string, kinematics):
    tyre = tyre_for("linear", kinematics, linear, string)
    x, p, _ = in_contact_profile(tyre.solve_static(0.01, mu=0.0))
    L = x.max() - x.min()
    assert np.all(np.interp([-L / 4, L / 4], x, p) < 0.90 * p.max())
    x, p, _ = in_contact_profile(tyre.solve_static(0.05, mu=0.0))
    L = x.max() - x.min()
    assert p[np.abs(x) <= L / 4].min() >= FLAT_TOP[kinematics] * p.max()


@pytest.mark.parametrize("kinematics", KINEMATICS)
def test_string_sidewall_central_dip_deepens(linear, string, kinematics):
    """Exact kinematics: a much deeper dip (measured 0.671, 0.652, 0.604 of the peak at 30/40/50 mm): the
    string belt's hoop force is 0.30 N there (docs/MODEL.md 10)."""
    tyre = tyre_for("string", kinematics, linear, string)
    dips = []
    for d in (0.03, 0.04, 0.05):
        x, p, _ = in_contact_profile(tyre.solve_static(d, mu=0.0))
        dips.append(np.interp(0.0, x, p) / p.max())
    assert dips[-1] <= 0.95
    assert dips[0] > dips[1] > dips[2]


@pytest.mark.parametrize("kinematics", KINEMATICS)
def test_string_softer_than_linear(linear, string, kinematics):
    """Measured string / linear sidewall load at 20-50 mm: 0.82-0.77 (linear kinematics), 0.59-0.49 (exact)."""
    for d in (0.02, 0.03, 0.04, 0.05):
        soft = tyre_for("string", kinematics, linear, string).solve_static(d, mu=0.0).vertical_load_N
        assert soft < tyre_for("linear", kinematics, linear, string).solve_static(d, mu=0.0).vertical_load_N


# |p_x| of the outermost contact element / peak |p_x|, 30 mm, 400 nodes: measured 0.0037 (linear), 0.118
# (exact). It is where the last element touched down, not a converged quantity: linear kinematics give 0.22 /
# 0.0037 / 0.034 at 10 / 30 / 50 mm (400 nodes) and 0.18 / 0.40 / 0.14 at 100 nodes.
EDGE_SHEAR = {"linear": 0.01, "nonlinear": 0.15}


@pytest.mark.parametrize("kinematics", KINEMATICS)
def test_tread_shear_points_to_the_contact_centre(linear, string, kinematics):
    """mu = 1. The tread tips of the flattening belt move towards the centre (the rotation of the belt
    normal, l_tread*beta, beats the inextensible stretch of the belt), the road holds them back: the
    road's friction on the tyre (p_x of MODEL.md 4) points outwards and the tread's shear on the road,
    -p_x, points towards the contact centre, as the paper's horizontal pressure."""
    x, p_v, p_x = in_contact_profile(tyre_for("linear", kinematics, linear, string).solve_static(0.03, mu=1.0))
    shear_on_road = -p_x
    peak = np.abs(p_x).max()
    assert np.all(shear_on_road[x < -0.1 * x.max()] > 0) and np.all(shear_on_road[x > 0.1 * x.max()] < 0)
    edge = np.argmax(x)
    assert abs(p_x[edge]) <= EDGE_SHEAR[kinematics] * peak  # small at the contact ends
    assert np.abs(p_x).argmax() not in (0, len(x) - 1)


@pytest.mark.xfail(strict=True, reason=(
    "paper (MODEL.md 8): p_x negligible at the contact centre. Measured over the central quarter |x| <= L/8: "
    "0.39, 0.89, 0.87 of the peak |p_x| at 10, 30, 50 mm (l_tread = 10 mm); the model's shear rises linearly "
    "from the centre and peaks at |x| = 0.18-0.27 L. See issue 10 (p_x against l_tread)."))
@pytest.mark.parametrize("deflection", [0.01, 0.03, 0.05])
def test_horizontal_pressure_negligible_over_the_central_quarter(linear, deflection):
    """Not at x = 0, where the odd p_x vanishes by symmetry: over the central quarter of the contact,
    against the peak |p_x| (the scale the paper's statement is about)."""
    x, _, p_x = in_contact_profile(linear.solve_static(deflection, mu=1.0))
    L = x.max() - x.min()
    assert np.abs(p_x[np.abs(x) <= L / 8]).max() <= 0.1 * np.abs(p_x).max()


# --- modal convergence ---------------------------------------------------------------------------------

def test_vertical_load_converges_with_cut_off(linear):
    complete = linear.solve_static(0.03, mu=0.0).vertical_load_N
    errors = [abs(Tyre(modes=f).solve_static(0.03, mu=0.0).vertical_load_N / complete - 1)
              for f in (100.0, 200.0, 400.0, 1000.0)]
    assert errors[-1] <= 8e-4  # measured 3.2e-4 (1000 Hz); 3.8 %, 0.78 % at 200, 400 Hz (breathing kept)
    assert errors[0] > errors[1] > errors[2] > errors[3]


def test_condensation_is_exact(linear_1k):
    """Linear sidewall: the ring condensed onto the contact window equals the all-modes NLP."""
    # mu = 1: both stop the friction fixed point at its tolerance (touch-down points to 1e-8 m).
    # measured: forces 8.3e-13 / 1.8e-7 of the peak, eta 6.1e-14 / 2.1e-9 of its largest (mu = 0 / 1)
    for mu, tol_f, tol_eta in ((0.0, 3e-12, 3e-13), (1.0, 5e-7, 6e-9)):
        a = linear_1k.static_solver(method="ipopt").solve(0.03, mu=mu)
        b = linear_1k.static_solver(method="ipopt", condense=False).solve(0.03, mu=mu)
        assert np.abs(a.contact.force_y_N - b.contact.force_y_N).max() <= tol_f * a.contact.force_y_N.max()
        assert np.abs(a.eta - b.eta).max() <= tol_eta * np.abs(a.eta).max()


def test_friction_path_converges_with_increments(linear_1k):
    """Second-order touch-down interpolation: the default increments are within 3 % of a 4x finer path."""
    def horizontal(result):
        return dict(zip(result.contact.node, result.contact.pressure_horizontal_Pa))
    coarse = linear_1k.solve_static(0.03, mu=1.0, increments=6)
    default = linear_1k.solve_static(0.03, mu=1.0, increments=12)  # the uniform IPOPT default at 30 mm
    fine = linear_1k.solve_static(0.03, mu=1.0, increments=4 * default.solver.increments)
    ref, peak = horizontal(fine), fine.peak_pressure_horizontal_Pa
    err = [max(abs(v - ref[k]) for k, v in horizontal(r).items() if k in ref) / peak for r in (coarse, default)]
    assert err[1] < err[0] and err[1] <= 0.03  # measured 6.2 % (6 increments), 2.5 % (default, 12)
    assert abs(default.vertical_load_N / fine.vertical_load_N - 1) <= 1e-5  # measured 3.9e-6


# --- independent small-displacement solution -------------------------------------------------------------

RAW = ("R", "b", "d", "E", "P", "k_r", "k_theta", "R_w", "l_string", "l_tread", "k_tread_r", "k_tread_t", "n_nodes")


def string_pull(p, L):
    """Pull (N) of both sidewalls on one node at chord L (MODEL.md 3), written here: w from
    L (pi - 2w) = 2 l_string cos w by bracketing (brentq), F_s = 2 P ds l_string sin w / (pi - 2w)."""
    brentq = pytest.importorskip("scipy.optimize").brentq
    ds = 2 * math.pi * p["R"] / p["n_nodes"]
    ls = p["l_string"]
    w = brentq(lambda w: L * (math.pi - 2 * w) - 2 * ls * math.cos(w), -math.pi / 2 + 1e-14, math.pi / 2 - 1e-14,
               xtol=1e-15, rtol=1e-15)
    return 2 * p["P"] * ds * ls * math.sin(w) / (math.pi - 2 * w)


def small_displacement_contact(p, sidewall, deflection, kinematics="linear"):
    """Frictionless contact of the ring with a thin tread, written from MODEL.md alone in numpy/scipy
    (no casadi_tyre code: not its modal basis, eigen-solver, inflation or kernels).

    Ring: for each harmonic n = 0..n_nodes/4 (the complete model) the two patterns
    (u_r, u_theta) = (a cos n th, b sin n th) and (a sin n th, -b cos n th) have the stiffness matrix
    L_n K_n of MODEL.md 2.1 (L_n = pi R, 2 pi R for n = 0), so the flexibility of the node states
    z = (u_r, u_theta, beta = (u_theta - u_r')/R) is G = sum_n S_n (L_n K_n)^-1 S_n^T with the closed-form
    pattern values S_n: no eigenvectors, no modal masses. String sidewall: k_r = 0 in K_n, and the string
    linearised about the inflated state (own string formula and own inflation, :func:`string_pull`):
    radial foundation dF_s/dL / ds and tangential k_theta + F_s0 / ((R + u_r0) ds) (the pre-tensioned
    string turns with the node). Uniform node springs equal a continuous foundation for n <= n_nodes/4
    (discrete orthogonality).
    Contact: a vertical force f_i >= 0 at tip i does the virtual work of the linearised tip height
    J_i z_i, J_i = (-cos th, sin th, l_tread sin th); the tread deforms by f (cos^2 phi / K_r + sin^2 phi / K_t)
    with phi = th + beta the rotated belt normal (a fixed point on beta: this rotation is first order in the
    tread compliance); the linear complementarity problem is solved by an active-set iteration.
    ``kinematics="nonlinear"`` (linear sidewall): the stiffness is the exact energy's second variation about
    its own inflated circle (the shared KINEMATICS.md 2(ii), written here): u0/R = N/(K + k_r R^2 - N),
    rho0 = R + u0, hoop force T0 = K u0/R, and per harmonic
    D/(R rho0)^2 [n^4 n^3; n^3 n^2] + K/R^2 [1 n; n n^2] + T0/(R rho0) [n^2 n; n 1] - P b/R [1 n; n 1]
    + diag(k_r, k_theta).
    Returns (f per node (N), u_r0 (m))."""
    R, b, l, n_nodes = p["R"], p["b"], p["l_tread"], p["n_nodes"]
    D, K, N = p["E"] * b * p["d"] ** 3 / 12, p["E"] * b * p["d"], p["P"] * b * R
    ds = 2 * math.pi * R / n_nodes
    k_r, k_t = p["k_r"], p["k_theta"]
    exact = kinematics == "nonlinear"
    if exact:
        assert sidewall == "linear"
        u0 = R * N / (K + k_r * R**2 - N)
        rho0, T0, Pb = R + u0, K * u0 / R, p["P"] * b
    elif sidewall == "linear":
        u0 = p["P"] * b / (K / R**2 + k_r)
    else:
        brentq = pytest.importorskip("scipy.optimize").brentq
        u0 = brentq(lambda u: K / R**2 * u * ds - p["P"] * b * ds + string_pull(p, R + u - p["R_w"]), 0.0, 0.01,
                    xtol=1e-16)
        L0, h = R + u0 - p["R_w"], 1e-7
        k_r = (string_pull(p, L0 + h) - string_pull(p, L0 - h)) / (2 * h) / ds
        k_t = k_t + string_pull(p, L0) / (R + u0) / ds
    theta = 2 * math.pi * np.arange(n_nodes) / n_nodes
    window = np.flatnonzero(np.cos(theta) > 0.8)
    th, W = theta[window], len(window)
    G = np.zeros((3 * W, 3 * W))
    for n in range(n_nodes // 4 + 1):
        off = D * n**3 / R**4 + K * n / R**2 + N * n / R**2
        Kn = np.array([[D * n**4 / R**4 + K / R**2 + N * n**2 / R**2 + k_r, off],
                       [off, D * n**2 / R**4 + K * n**2 / R**2 + N * n**2 / R**2 + k_t]])
        if exact:
            Kn = (D / (R * rho0) ** 2 * np.array([[n**4, n**3], [n**3, n**2]])
                  + K / R**2 * np.array([[1, n], [n, n**2]])
                  + T0 / (R * rho0) * np.array([[n**2, n], [n, 1]]) - Pb / R * np.array([[1, n], [n, 1]])
                  + np.diag([k_r, k_t]))
        c, s = np.cos(n * th), np.sin(n * th)
        patterns = [(1 + 0 * th, 1 + 0 * th, 0 * th, 1 / R + 0 * th, 2 * math.pi * R)] if n == 0 else \
            [(c, s, n * s / R, s / R, math.pi * R), (s, -c, -n * c / R, -c / R, math.pi * R)]
        for ur, ut, beta_a, beta_b, length in patterns:
            S = np.block([[ur[:, None], 0 * th[:, None]], [0 * th[:, None], ut[:, None]],
                          [beta_a[:, None], beta_b[:, None]]])
            G += S @ np.linalg.solve(length * Kn, S.T)
    J = np.hstack([np.diag(-np.cos(th)), np.diag(np.sin(th)), np.diag(l * np.sin(th))])
    A = J @ G @ J.T  # tip height per unit vertical force
    area = b * ds
    kr, kt = p["k_tread_r"] * area, p["k_tread_t"] * area
    road = -(R + u0 + l) + deflection
    tip0 = -(R + u0 + l) * np.cos(th)

    def lcp(phi):
        compliance = np.cos(phi) ** 2 / kr + np.sin(phi) ** 2 / kt
        active = np.flatnonzero(tip0 < road)
        for _ in range(100):
            f = np.zeros(W)
            f[active] = np.linalg.solve(np.diag(compliance[active]) + A[np.ix_(active, active)], road - tip0[active])
            tip = tip0 + A @ f
            new = set(active[f[active] > 0]) | set(np.flatnonzero((tip < road - 1e-13) & (f == 0)))
            if new == set(active):
                return f, (G @ (J.T @ f))[2 * W:]
            active = np.array(sorted(new))
        raise RuntimeError("active set did not settle")

    f, beta = lcp(th)
    for _ in range(50):
        f_new, beta = lcp(th + beta)
        if np.abs(f_new - f).max() <= 1e-12 * f.max():
            break
        f = f_new
    out = np.zeros(n_nodes)
    out[window] = f_new
    return out, u0


@pytest.fixture(scope="module")
def thin_tread(params):
    return params.with_overrides(l_tread=0.5e-3)


# (deflection, measured |load error|, measured max node-force error / peak); tolerances are 2.5x these
# (and at least 5e-5: the 2 mm case agrees to 1e-5 on 7 nodes, below what the NLP tolerance warrants).
# What is left is the second-order tread kinematics the reference linearises (l_tread beta^2/2, the
# moment arm of the tread deformation), which grows with the belt rotation at the contact edge.
LINEAR_CASES = [(0.002, 1.3e-5, 6.4e-5), (0.005, 6.2e-6, 3.2e-4), (0.01, 1.4e-4, 6.8e-4),
                (0.02, 3.4e-4, 5.7e-4), (0.03, 4.4e-4, 9.5e-4)]


@pytest.mark.parametrize("deflection, load_err, force_err", LINEAR_CASES)
def test_linear_sidewall_agrees_with_independent_small_displacement_solution(thin_tread, deflection, load_err,
                                                                               force_err):
    raw = {k: thin_tread[k] for k in RAW}
    f, u0 = small_displacement_contact(raw, "linear", deflection)
    result = Tyre(thin_tread, modes="complete").solve_static(deflection, mu=0.0)
    assert result.inflation.u_r0 == pytest.approx(u0, rel=1e-14)  # measured 2.4e-15
    ours = np.zeros_like(f)
    ours[result.contact.node] = result.contact.force_y_N
    assert set(np.flatnonzero(ours > 1e-6 * f.max())) == set(np.flatnonzero(f > 0))  # the same nodes touch
    assert abs(result.vertical_load_N / f.sum() - 1) <= max(2.5 * load_err, 5e-5)
    assert np.abs(ours - f).max() <= max(2.5 * force_err, 5e-5) * f.max()


# String sidewall against its linearisation about the inflated state: the library's string is the full
# nonlinear one, whose radial stiffness falls by ~9 % per mm the belt is pushed in (own formula:
# dF_s/dL = 1.70e6, 1.54e6, 1.41e6 N/m^2 at 0, -1, -2 mm). So the linearised reference is the d -> 0 limit:
# measured load error -0.45 %, -0.96 %, -2.14 % at 0.5, 1, 2 mm (max node-force error 0.26, 0.73, 1.6 % of
# the peak); the linearisation holds to 0.5 % below 0.5 mm and the error is first order in d.
STRING_CASES = [(0.0005, -4.5e-3, 2.6e-3), (0.001, -9.6e-3, 7.3e-3), (0.002, -2.14e-2, 1.64e-2)]


def test_string_sidewall_tends_to_its_linearisation_at_small_deflection(thin_tread):
    raw = {k: thin_tread[k] for k in RAW}
    tyre = Tyre(thin_tread, sidewall="string", modes="complete")
    errors = []
    for deflection, load_err, force_err in STRING_CASES:
        f, u0 = small_displacement_contact(raw, "string", deflection)
        result = tyre.solve_static(deflection, mu=0.0)
        assert result.inflation.u_r0 == pytest.approx(u0, rel=4e-12)  # measured 1.2e-12 (own string formula)
        ours = np.zeros_like(f)
        ours[result.contact.node] = result.contact.force_y_N
        errors.append(result.vertical_load_N / f.sum() - 1)
        # softer than the linearisation (the string's stiffness falls as it is pushed in), by the measured amount
        assert 0.8 * load_err >= errors[-1] >= 1.25 * load_err
        assert np.abs(ours - f).max() <= 1.25 * force_err * f.max()
    # first order in d: doubling the deflection doubles the linearisation error
    assert 1.9 <= errors[1] / errors[0] <= 2.5 and 1.9 <= errors[2] / errors[1] <= 2.5


# Exact kinematics (docs/MODEL.md 10) against the same reference built on the exact energy's inflated
# second variation (100 nodes, linear sidewall). The linearisation is the d -> 0 limit: measured load error
# -0.0731 %, -0.1448 %, -0.2841 % at 0.25, 0.5, 1 mm (max node-force error the same: few nodes touch), first
# order in d. The cubic terms are as large as the quadratic ones already at 1 mm: the contact edge rotates
# the belt by beta ~ sqrt(2 d / R) = 0.08, and beta^2/2 = 3e-3 is the inflated hoop strain u0/R = 2e-3.
# (Against MODEL.md's K_n instead, the d -> 0 difference stays -0.88 %: the O(u0/R) terms of KINEMATICS.md.)
EXACT_CASES = [(0.00025, -7.31e-4), (0.0005, -1.448e-3), (0.001, -2.841e-3)]


def test_exact_kinematics_tend_to_their_linearisation_at_small_deflection(thin_tread):
    thin = thin_tread.with_overrides(n_nodes=100)
    raw = {k: thin[k] for k in RAW}
    tyre = Tyre(thin, kinematics="nonlinear")
    errors = []
    for deflection, load_err in EXACT_CASES:
        f, u0 = small_displacement_contact(raw, "linear", deflection, kinematics="nonlinear")
        result = tyre.solve_static(deflection, mu=0.0)
        assert result.inflation.u_r0 == pytest.approx(u0, rel=1e-14)  # measured 0 (closed form both sides)
        ours = np.zeros_like(f)
        ours[result.contact.node] = result.contact.force_y_N
        assert set(np.flatnonzero(ours > 1e-6 * f.max())) == set(np.flatnonzero(f > 0))
        errors.append(result.vertical_load_N / f.sum() - 1)
        assert errors[-1] == pytest.approx(load_err, rel=0.02)  # the measured values, to 2 %
        assert np.abs(ours - f).max() <= 1.02 * abs(load_err) * f.max()
    # first order in d (measured ratios 1.98, 1.96)
    assert 1.9 <= errors[1] / errors[0] <= 2.05 and 1.9 <= errors[2] / errors[1] <= 2.05


# --- inflation ---------------------------------------------------------------------------------------

def test_inflated_state(params):
    lin = TyreModel(params, "linear")
    assert lin.inflated.u_r0 == pytest.approx(params.P * params.b / (params.K / params.R**2 + params.k_r), rel=1e-12)
    st = TyreModel(params, "string")
    u0 = st.inflated.u_r0
    # breathing equilibrium: K/R^2 u0 ds = P b ds - F_s (one node, uniform state)
    F_s = st.inflated.string_force
    assert params.K / params.R**2 * u0 * params.ds == pytest.approx(params.P * params.b * params.ds - F_s, rel=4e-12)  # 1.3e-12
    # MODEL.md 7: l_string chosen so that the string's radial stiffness at inflation is ~ k_r ds
    h = 1e-7
    pull = lambda u: -float(st.string(ca.DM([u, 0.0]), st.p)[1][0])  # noqa: E731
    assert (pull(u0 + h) - pull(u0 - h)) / (2 * h) == pytest.approx(params.k_r * params.ds, rel=0.02)


def test_result_reports_inflation_and_breathing(linear, string):
    r = linear.solve_static(0.0, mu=0.0)  # d = 0: first touch, no contact (no NLP is solved)
    assert r.vertical_load_N == 0.0 and r.contact_length_m == 0.0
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
    solver = StaticSolver(TyreModel(params, "linear", 1000.0), StaticOptions(max_iter=2, method="ipopt"))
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
    """A failed NLP is solved once more with the adaptive barrier, the status says so, and the answer is
    what a solve with the adaptive barrier alone gets. The failure is made deterministic: started at
    barrier mu_init = 1, the monotone barrier needs 18 iterations here (measured), so max_iter = 15 stops it;
    the adaptive one needs 12. (The sweep work's original reproduction, 600 Hz at 2 mm stalling at 500
    iterations, was an accident of round-off: it converges to the acceptable level since the harmonic
    coefficients are read off the mode amplitudes.)"""
    params = load_parameters().with_overrides(n_nodes=100)
    tyre = Tyre(params, modes=600.0, keep_breathing=False)
    options = dict(max_iter=15, ipopt={"mu_init": 1.0}, method="ipopt")
    result = tyre.static_solver(**options).solve(0.002, mu=0.0)
    assert result.solver.status == "Solve_Succeeded (adaptive barrier after Maximum_Iterations_Exceeded)"
    assert result.solver.nlp_solves == 2
    assert tyre.static_solver(**{**options, "max_iter": 30}).solve(0.002, mu=0.0).solver.iterations > 15
    direct = tyre.static_solver(ipopt={"mu_strategy": "adaptive", "mu_init": 1.0}, max_iter=15,
                                method="ipopt").solve(0.002, mu=0.0)
    assert direct.solver.nlp_solves == 1
    assert result.vertical_load_N == pytest.approx(direct.vertical_load_N, rel=1e-12)


def test_solver_failure_after_the_fallback_names_both(params):
    with pytest.raises(SolverError, match=r"also with the adaptive barrier") as info:
        Tyre(params, modes=1000.0).static_solver(max_iter=2, method="ipopt").solve(0.03, mu=0.0)
    assert info.value.status == "Maximum_Iterations_Exceeded" and info.value.iterations == 2
