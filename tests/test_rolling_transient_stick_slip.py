"""The located stick/slip boundary of transient rolling (``TransientRollingOptions(stick_slip="located")``,
docs/MODEL.md 9.5; ``rolling_edge.kinks`` on the conveyor's slots at each step's end).

Against the steady solver's located boundary (``RollingOptions(stick_slip="located")``, 9.4): another algorithm
(one Newton solve of the periodic state) for the same discrete model, sharing the kernels and the boundary search
(a consistency check of the marching, not of the weights: tests/test_rolling_stick_slip.py), so the settled transient must
reproduce it to the settling error, in the forces (kink-weighted integrals) and in the fields (point values).
Model: tsotras2009, 600 Hz (32 columns), refine 2 (177 slots), d = 20 mm, V = 10 m/s, BDF2, located touch-down,
0.5 s from the static start; measured agreement in the comments. Also the Woodbury solve of the step Jacobian
with the boundaries' low-rank part against a dense solve.
"""

import numpy as np
import pytest

from casadi_tyre import Tyre
from casadi_tyre.solvers.rolling_linalg import CondensedLU, LowRankLU

D, V, REFINE = 0.02, 10.0, 2


@pytest.fixture(scope="module")
def tyre():
    return Tyre("tsotras2009", modes=600.0)


def _differences(r, st):
    """(F_z, F_x relative, pressure, shear relative to the peak)."""
    return (abs(r.vertical_load_N / st.vertical_load_N - 1), abs(r.longitudinal_force_N / st.longitudinal_force_N - 1),
            *(np.max(np.abs(a - b)) / np.max(np.abs(b)) for a, b in ((r.pressure_vertical_Pa, st.pressure_vertical_Pa),
                                                                     (r.pressure_horizontal_Pa, st.pressure_horizontal_Pa))))


@pytest.mark.slow
# (F_z, F_x, pressure, shear) tolerances, ~5x the measured differences below
@pytest.mark.parametrize("slip, tol", [(0.05, (5e-7, 5e-11, 8e-6, 3e-6)), (0.01, (3e-7, 4e-5, 4.5e-5, 1.2e-4))])
def test_settled_located_transient_is_the_steady_located_solution(tyre, slip, tol):
    """Measured: K = 0.05 (three boundaries: stick -> slip at slots 73, 99, slip -> stick at 91; 32 sliding, 20
    sticking slots) F_z 9.1e-8, F_x 6.5e-12, pressure / shear 1.7e-6 / 6.1e-7 of their peaks; K = 0.01 F_z 5.6e-8,
    F_x 8.3e-6, fields 9.0e-6 / 2.5e-5 (at this refinement its slip zone is two slots, next to the lift-off: no
    boundary is located, "node" and "located" coincide there). Every slot in the same state. The steady "node"
    solution is 1.4e-4 away in F_x at K = 0.05: the test tells the two apart."""
    st = tyre.run_rolling(D, V, slip=slip, refine=REFINE, scheme="bdf2", stick_slip="located")
    r = tyre.run_rolling(D, V, slip=slip, steady=False, duration=0.5, refine=REFINE, stick_slip="located")
    diff = _differences(r, st)
    print("settled located vs steady located (F_z, F_x, pressure, shear):", diff, r.solver["kink_moves"])
    assert r.solver["status"] == "settled"
    assert all(d < t for d, t in zip(diff, tol)), (diff, tol)
    assert np.all(r.state == st.state)
    if slip == 0.05:
        assert r.force_weight is not None and np.count_nonzero(r.force_weight != 1) == 12  # three boundaries
        node = tyre.run_rolling(D, V, slip=slip, refine=REFINE, scheme="bdf2", stick_slip="node")
        assert _differences(node, st)[1] > 100 * tol[0]  # measured 1.4e-4: far beyond the settling error
        # the history's forces are the kink-weighted integrals too
        assert r.history["longitudinal_force_N"][-1] == pytest.approx(r.longitudinal_force_N, rel=1e-12)
    else:
        assert st.force_weight is None and r.force_weight is None


@pytest.mark.parametrize("seed", [0, 1])
def test_low_rank_solve_equals_the_dense_system(seed):
    """CondensedLU of a random step Jacobian plus two rank-one terms u v^T against a dense solve of the same
    matrix. Measured: 9.9e-16 / 1.4e-15 of the solution (round-off)."""
    rng = np.random.default_rng(seed)
    m, J = 7, 11
    jl = rng.normal(size=(6, J, 9))
    jl[0:2, :, 6:8] += 4 * np.eye(2)[:, None, :]
    Tz3, Dz3 = rng.normal(size=(3, J, m)), rng.normal(size=(3, J, m))
    P = rng.normal(size=(m, m)) + 10 * np.eye(m)
    base = CondensedLU(jl, Tz3, Dz3, P)
    n = base.shape[0]
    # the base matrix column by column from its own solve (independent of its internals), then the dense sum
    A0 = np.linalg.inv(np.column_stack([base.solve(e) for e in np.eye(n)]))
    pairs = [(np.r_[rng.normal(size=m), np.zeros(n - m)], rng.normal(size=n)) for _ in range(2)]
    A = A0 + sum(np.outer(u, v) for u, v in pairs)
    rhs = rng.normal(size=n)
    x = LowRankLU(base, pairs).solve(rhs)
    ref = np.linalg.solve(A, rhs)
    assert np.abs(x - ref).max() <= 1e-14 * np.abs(ref).max()
