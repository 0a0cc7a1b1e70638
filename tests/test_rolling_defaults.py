"""The steady rolling solver's default discretisation (issue 11, MODEL.md 9.4): second-order transport with the
located touch-down, as in the transient, and its robustness over the operating grid (every case converges and
closes the power balance F_r V = dissipation, an energy balance the solver does not impose).

1000 Hz model, tsotras2009, d = 20 mm, V = 10 m/s unless stated, default refine 4.
"""

import pytest

from casadi_tyre import Tyre
from casadi_tyre.solvers.rolling import RollingOptions
from casadi_tyre.solvers.rolling_transient import TransientRollingOptions


def test_steady_and_transient_defaults_agree():
    steady, transient = RollingOptions(), TransientRollingOptions()
    assert (steady.scheme, steady.edge) == ("bdf2", "located")
    assert (transient.scheme, transient.edge) == (steady.scheme, steady.edge)
    assert RollingOptions(scheme="euler").edge == "node"  # the located edge follows the scheme (9.4)


# name, Tyre keywords, run_rolling keywords, power balance limit (fraction of the input power). Measured
# balance error with the default (bdf2 + located) / the previous default (euler + node), 2026-12-18:
#   K = 1: -7.56 W of 92.3 kW (-0.008 %) / +0.062 %;  K = -0.99: -0.004 W of 85.7 kW / +0.001 %
#   K = 0.05: -1.91 W of 5.04 kW (-0.038 %) / +0.82 %;  V = 40 m/s: -15.7 W of 9.10 kW (-0.17 %) / -0.69 %
#   d = 1 mm (refine 8): -0.258 W of 59.4 W (-0.43 %; refine 4: -1.38 %, refine 16: -0.20 %) / (refine 4) -2.4 %
#   d = 5 mm: -0.24 % / -0.14 %;  d = 50 mm: -0.11 % / +0.17 %;  string sidewall: -1.41 W of 918 W (-0.15 %) / +0.18 %
#   torque 300 N*m: -0.15 % / +0.013 %;  load 5000 N (d = 12.757 mm): -0.20 % / -0.26 %
#   undamped tread: -0.054 W of 228 W (-0.024 %) / +1.39 %
# With the stick/slip boundary located (the default since, docs/MODEL.md 9.4; re-measured 2026-12-18 13:30 UTC):
# K = 0.05 -1.98 W (-0.039 %, one point -1.91 W), torque 300 N*m -2.02 W of 1276 W (-0.158 %, one point -1.95 W);
# the other cases locate no boundary (no stick zone, or its slip zone below three points): unchanged
UNDAMPED = {"c_tread_r": 0.0, "c_tread_t": 0.0}
GRID = [
    ("K=1", {}, dict(deflection=0.02, slip=1.0), 3e-4),
    ("K=-0.99", {}, dict(deflection=0.02, slip=-0.99), 5e-7),
    ("K=0.05", {}, dict(deflection=0.02, slip=0.05), 1e-3),
    ("V=40", {}, dict(deflection=0.02, speed=40.0), 5e-3),
    ("d=1mm", {}, dict(deflection=0.001, refine=8), 1e-2),
    ("d=5mm", {}, dict(deflection=0.005), 5e-3),
    ("d=50mm", {}, dict(deflection=0.05), 5e-3),
    ("string", dict(sidewall="string"), dict(deflection=0.02), 5e-3),
    ("torque", {}, dict(deflection=0.02, torque=300.0), 5e-3),
    ("load", {}, dict(load=5000.0), 5e-3),
    ("undamped", dict(overrides=UNDAMPED), dict(deflection=0.02), 1e-3),
]


@pytest.mark.parametrize("name, tyre_kw, run_kw, limit", GRID, ids=[g[0] for g in GRID])
def test_default_converges_and_closes_the_power_balance(name, tyre_kw, run_kw, limit):
    tyre = Tyre("tsotras2009", modes=1000.0, **tyre_kw)
    run_kw = {"speed": 10.0, **run_kw}
    r = tyre.run_rolling(**run_kw)
    assert r.solver["status"] == "converged" and (r.solver["scheme"], r.solver["edge"]) == ("bdf2", "located")
    p = r.power_W
    assert abs(p["balance_error"]) < limit * p["input"]
    if abs(run_kw.get("slip", 0.0)) > 0.5:  # every element slides: |F_x| = mu F_z (measured 1.4e-8 at K = 1)
        assert abs(r.longitudinal_force_N) == pytest.approx(tyre.params.mu * r.vertical_load_N, rel=1e-7)
    if "load" in run_kw:  # the load found by root finding
        assert r.vertical_load_N == pytest.approx(run_kw["load"], rel=1e-4)
    if "torque" in run_kw:  # the contact-side moment is the imposed torque
        assert r.wheel_torque_Nm == pytest.approx(run_kw["torque"], abs=1e-6)
