"""Property-based test (hypothesis): every static solve of a valid input either satisfies the physics
checks or raises a CasadiTyreError with a clear message, never anything else.

Drawn: moderate perturbations of the default parameter set inside physically sensible sub-ranges of
the schema, the sidewall, small node grids (8..40 nodes, odd and even), the mode selection (complete,
a cut-off or an explicit list), two deflections d1 < d2 and mu. Checked at both deflections: everything finite, no
tension (F_y >= 0), the Coulomb cone |F_x| <= mu F_y, the contact forces balance the force the belt
passes to the wheel (when the kept modes contain the rigid translation, see
:func:`translates`), and the load grows with the deflection.
"""

import math

import numpy as np
import pytest

from casadi_tyre import CasadiTyreError, Tyre, load_parameters

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, note, settings, strategies as st  # noqa: E402

DEFAULT = load_parameters()
#: (name, lowest factor, highest factor) of the multiplicative perturbations of the default set
FACTORS = [
    ("E", 0.5, 2.0), ("d", 0.7, 1.4), ("rho", 0.7, 1.4), ("P", 0.5, 1.5), ("k_r", 0.5, 2.0),
    ("k_theta", 0.5, 2.0), ("beta", 0.5, 2.0), ("l_tread", 0.5, 1.5), ("k_tread_r", 0.3, 3.0),
    ("c_tread_r", 0.5, 2.0), ("k_tread_t", 0.3, 3.0), ("c_tread_t", 0.5, 2.0), ("b", 0.7, 1.4),
]


@st.composite
def cases(draw):
    values = {name: DEFAULT[name] * draw(st.floats(lo, hi), label=name) for name, lo, hi in FACTORS}
    R = draw(st.floats(0.25, 0.35), label="R")
    gap = draw(st.floats(0.09, 0.13), label="R - R_w")
    values.update(R=R, R_w=R - gap, l_string=gap * draw(st.floats(1.06, 1.25), label="l_string / gap"),
                  n_nodes=draw(st.sampled_from([8, 9, 12, 16, 17, 21, 24, 32, 40]), label="n_nodes"))
    params = DEFAULT.with_overrides(values)
    sidewall = draw(st.sampled_from(["linear", "string"]), label="sidewall")
    low_modes = [(0, "tangential"), (0, "rotation"), (1, "radial"), (1, "tangential"), (2, "radial"),
                 (2, "tangential")]  # present for every n_nodes >= 8
    modes = draw(st.one_of(st.just("complete"), st.floats(60.0, 2000.0),
                           st.lists(st.sampled_from(low_modes), min_size=1, max_size=6, unique=True)), label="modes")
    d_max = 0.5 * gap
    d1 = draw(st.sampled_from([0.0, 0.1, 0.3, 0.5]), label="d1 / d_max") * d_max
    d2 = d1 + draw(st.floats(0.2, 0.5), label="(d2 - d1) / d_max") * d_max
    mu = draw(st.sampled_from([0.0, 0.3, 1.0, 1.5]), label="mu")
    return params, sidewall, modes, d1, d2, mu


def clear(error: Exception) -> None:
    """A clear message: one readable sentence-like line, no CasADi internals or traceback."""
    text = str(error)
    assert len(text) > 20, text
    assert "Traceback" not in text and ".cpp" not in text and "\n" not in text.strip(), text


def translates(basis) -> bool:
    """Whether the kept modes span the rigid translation of the ring (both n = 1 groups).

    Only then do the contact forces balance the wheel force exactly: the reduced equilibrium
    Phi^T (K u - F) = 0 holds the resultant (the work of F on a rigid translation t) only if t is in
    the span of Phi. A cut-off below the n = 1 tangential mode (855 Hz in the default set) keeps the
    n = 1 radial mode alone, which is not a translation (its radial and tangential amplitudes differ)."""
    kept = {m.key for m in basis.modes}
    return {(1, "radial"), (1, "tangential")} <= kept


def check_physics(result, mu: float, translation: bool) -> None:
    c = result.contact
    for name in ("x_m", "y_m", "force_x_N", "force_y_N", "gap_m"):
        assert np.all(np.isfinite(getattr(c, name))), name
    assert np.all(np.isfinite(result.eta)) and np.all(np.isfinite(result.wheel_force_N))
    load = result.vertical_load_N
    scale = max(float(c.force_y_N.max()), 1e-9)
    assert c.force_y_N.min() >= -1e-8 * scale, "tensile contact force"
    assert np.all(np.abs(c.force_x_N) <= mu * c.force_y_N + 1e-7 * scale), "outside the friction cone"
    assert np.all(c.gap_m >= -1e-8), "penetration"
    if translation:
        contact = np.array([result.horizontal_force_N, load])
        assert np.abs(result.wheel_force_N - contact).max() <= 1e-6 * max(load, 1.0), "force balance"
    assert math.isfinite(result.contact_length_m) and math.isfinite(result.peak_pressure_vertical_Pa)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow], print_blob=True)
@given(case=cases())
def test_static_solves_are_physical_or_a_clear_error(case):
    params, sidewall, modes, d1, d2, mu = case
    note(f"params: {params.to_dict()}")
    try:
        tyre = Tyre(params, sidewall=sidewall, modes=modes)
        first = tyre.solve_static(d1, mu=mu)
        second = tyre.solve_static(d2, mu=mu)
    except CasadiTyreError as exc:
        clear(exc)
        return
    translation = translates(tyre.model.basis)
    for result in (first, second):
        check_physics(result, mu, translation)
    assert second.vertical_load_N > first.vertical_load_N, "load does not grow with the deflection"
    if d1 == 0:
        assert first.vertical_load_N == 0 and first.solver.status == "no contact"


def test_found_search_direction_too_small_at_a_solution_is_accepted():
    """Found by the property test: IPOPT stopped with Search_Direction_Becomes_Too_Small at a KKT point
    (scaled dual infeasibility 3.8e-12, barrier 1.6e-17) and the solve raised SolverError. It is a
    solution: accepted, with the status saying so, and the physics checks hold."""
    params = DEFAULT.with_overrides(
        R=0.3333776464646987, b=0.16692361534212177, d=0.00231482111673623, E=10459318473.087315,
        rho=10027.553255259012, P=179997.94365997027, k_r=1387693.4971245765, k_theta=312500.0,
        beta=0.0001405921053104231, R_w=0.20852870102785637, l_string=0.13733383998052656,
        l_tread=0.009705927830616494, k_tread_r=558243821.2567188, c_tread_r=1062458.9806429555,
        k_tread_t=304164390.1092891, c_tread_t=687011.7207914677, n_nodes=9)
    tyre = Tyre(params, sidewall="string", modes=1687.9197516875067)
    first, second = (tyre.solve_static(d, mu=0.0, method="ipopt") for d in (0.01872734181552635, 0.0395354993883334))
    assert second.solver.status == "Search_Direction_Becomes_Too_Small (at an acceptable KKT point)"
    for result in (first, second):
        check_physics(result, 0.0, translates(tyre.model.basis))
    assert second.vertical_load_N > first.vertical_load_N
