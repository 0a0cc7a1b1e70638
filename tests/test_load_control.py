"""Load control (issue 11: solve_static(load=...), CLI static --load): the deflection found by the
log-secant search reproduces a directly solved load case; bad loads are clear errors."""

import math

import pytest

from casadi_tyre import ParameterError, Tyre, load_parameters
from casadi_tyre.cli import main

PARAMS = load_parameters().with_overrides(n_nodes=120)


@pytest.mark.parametrize("mu, d", [(0.0, 0.004), (0.0, 0.031), (1.0, 0.02)])
def test_round_trip(mu, d):
    """Solve at d, then ask for that load: the search must return d. It stops at 1e-8 of the load (that
    assertion is its criterion); the deflection is the check: F ~ d^1.1-1.4, so d within 1e-8 (measured
    9e-14, 1.8e-9 and 3e-13 for the three cases; with friction each trial deflection is its own path)."""
    tyre = Tyre(PARAMS)
    direct = tyre.solve_static(d, mu=mu)
    found = tyre.solve_static(load=direct.vertical_load_N, mu=mu)
    assert found.vertical_load_N == pytest.approx(direct.vertical_load_N, rel=1e-8)
    assert found.deflection_m == pytest.approx(d, rel=1e-8)
    assert 1 <= found.solver.extra["deflection_solves"] <= 12


@pytest.mark.parametrize("load, match", [
    (-5.0, "valid range is F_z > 0 N"), (math.nan, "valid range is F_z > 0 N"), ("abc", "valid range is F_z > 0 N"),
    (1e8, r"valid range is \(0, .* N \(the load at the largest deflection"),
])
def test_bad_load(load, match):
    with pytest.raises(ParameterError, match=match):
        Tyre(PARAMS).solve_static(load=load, mu=0.0)


def test_deflection_xor_load_and_no_sensitivities():
    tyre = Tyre(PARAMS)
    with pytest.raises(ParameterError, match="exactly one of them"):
        tyre.solve_static(0.01, load=1000.0)
    with pytest.raises(ParameterError, match="exactly one of them"):
        tyre.solve_static()
    with pytest.raises(ParameterError, match="fixed deflection"):
        tyre.solve_static(load=1000.0, mu=0.0, sensitivities=["k_r"])


def test_cli_static_load(capsys):
    assert main(["static", "--load", "2000", "--mu", "0", "--set", "n_nodes=120", "--json"]) == 0
    import json

    out = json.loads(capsys.readouterr().out)
    assert out["vertical_load_N"] == pytest.approx(2000.0, rel=1e-8)
    with pytest.raises(SystemExit) as exc:
        main(["static", "--load", "2000", "--deflection", "0.01"])
    assert exc.value.code == 2
