"""The located touch-down of transient rolling (``TransientRollingOptions(edge="located")``, docs/MODEL.md 9.5).

Against the steady solver's located touch-down (``RollingOptions(edge="located")``, 9.4): an independent
algorithm (one Newton solve of the periodic state) for the same discrete model, so the settled transient
must reproduce it to the settling error. Model: tsotras2009, 600 Hz (32 columns), refine 2 (177 slots),
d = 20 mm, V = 10 m/s, BDF2, 0.5 s from the static start; measured agreement in the comments.
"""

import numpy as np
import pytest

from casadi_tyre import ParameterError, Tyre

D, V, REFINE = 0.02, 10.0, 2


@pytest.fixture(scope="module")
def tyre():
    return Tyre("tsotras2009", modes=600.0)


@pytest.fixture(scope="module")
def settled(tyre):
    return {k: tyre.run_rolling(D, V, slip=k, steady=False, duration=0.5, refine=REFINE, edge="located")
            for k in (0.0, 0.01)}


def _steady(tyre, slip, edge="located"):
    return tyre.run_rolling(D, V, slip=slip, refine=REFINE, scheme="bdf2", edge=edge)


def _agree(r, st, force_tol, field_tol):
    print("settled vs steady (F_z, F_x, pressure, shear):", r.vertical_load_N / st.vertical_load_N - 1,
          r.longitudinal_force_N / st.longitudinal_force_N - 1,
          *(np.max(np.abs(a - b)) / np.max(np.abs(b)) for a, b in ((r.pressure_vertical_Pa, st.pressure_vertical_Pa),
                                                                   (r.pressure_horizontal_Pa, st.pressure_horizontal_Pa))))
    assert r.solver["status"] == "settled"
    assert r.vertical_load_N == pytest.approx(st.vertical_load_N, rel=force_tol)
    assert r.longitudinal_force_N == pytest.approx(st.longitudinal_force_N, rel=force_tol)
    for a, b in ((r.pressure_vertical_Pa, st.pressure_vertical_Pa),
                 (r.pressure_horizontal_Pa, st.pressure_horizontal_Pa)):
        assert np.max(np.abs(a - b)) <= field_tol * np.max(np.abs(b))
    assert (r.state == st.state).all()


def test_settled_located_transient_is_the_steady_located_free_rolling(tyre, settled):
    """K = 0 at the located R_e against steady free rolling (the spin unknown). Measured: F_z 8775.5195 vs
    8775.5200 N (5.9e-8), F_x -132.5074 vs -132.4870 N (1.5e-4: BDF2's unfinished ring-down, settle variation
    2.5e-5 F_z), pressure / shear within 1.0e-5 / 7.9e-5 of their peaks, every slot in the same state; drive
    torque -6.7e-3 N m. The transient's own touch-down at one slot ("node") settles at -67.2 N here (the
    located R_e is a slip of 3.0e-4 for it); the steady "node" F_x is -132.297 N (1.4e-3 from "located")."""
    st = _steady(tyre, None)
    r = settled[0.0]
    _agree(r, st, 1e-3, 4e-4)
    assert abs(r.longitudinal_force_N / st.longitudinal_force_N - 1) < 1e-3  # measured 1.5e-4
    node = _steady(tyre, None, "node")  # the test resolves the edge treatment: "node" is 1.4e-3 away in F_x
    assert abs(node.longitudinal_force_N / st.longitudinal_force_N - 1) > 1e-3
    assert abs(r.wheel_torque_Nm) < 0.05  # measured -6.7e-3 N m (of F_z R ~ 2.6 kN m; "node" transient: 19.8)


@pytest.mark.parametrize("slip", [0.0, 0.01])
def test_settled_located_transient_is_the_steady_located_imposed_spin(tyre, settled, slip):
    """Imposed spin K = 0 and 0.01 against the steady solver at the same spin. Measured: K = 0: as free rolling
    (F_z 5.9e-8, F_x 1.5e-4); K = 0.01: F_z 8776.9248 vs 8776.9253 N (5.6e-8), F_x 1963.387 vs 1963.404 N
    (8.3e-6), pressure / shear within 9.0e-6 / 2.5e-5 of their peaks, every slot in the same state."""
    _agree(settled[slip], _steady(tyre, slip), 1e-3, 4e-4)


@pytest.mark.parametrize("name, steady_value, value", [("edge", "located", "node"), ("stick_slip", "node", "located"),
                                                     ("lift_off", "located", "node")])
def test_edge_options_of_a_given_steady_solver_must_match(name, steady_value, value):
    # the touch-down and the stick/slip boundary (tests/test_rolling_transient_stick_slip.py) alike
    from casadi_tyre.solvers.rolling import RollingOptions, SteadyRollingSolver
    from casadi_tyre.solvers.rolling_transient import TransientRollingOptions, TransientRollingSolver

    model = Tyre("tsotras2009", modes=200.0).model
    steady = SteadyRollingSolver(model, RollingOptions(refine=REFINE, scheme="bdf2", **{name: steady_value}))
    with pytest.raises(ParameterError, match=f"{name} '{steady_value}' differs from the transient's '{value}'"):
        TransientRollingSolver(model, TransientRollingOptions(refine=REFINE, **{name: value}), steady=steady)
    with pytest.raises(ParameterError, match=f"{name} = 'sub' is not valid"):
        TransientRollingOptions(**{name: "sub"})
