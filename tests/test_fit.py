"""Identification (issue 13, item 2): recovery of a known set from synthetic data, noise bands, bad data."""

import numpy as np
import pytest

from casadi_tyre import ParameterError, Tyre, load_parameters
from casadi_tyre.identification.fit import FitData, fit, read_data

BASE = load_parameters().with_overrides(n_nodes=120)
TRUTH = BASE.with_overrides(k_r=BASE.k_r * 1.3, k_tread_r=BASE.k_tread_r * 0.8, E=BASE.E * 1.2, b=BASE.b * 1.1)
NAMES = ["k_r", "k_tread_r", "E", "b"]


@pytest.fixture(scope="module")
def synthetic():
    """20 points: 10 deflections 5..40 mm at 1.5 and 2.5 bar, generated with TRUTH (linear sidewall)."""
    d, F, P = [], [], []
    for pressure in (1.5e5, 2.5e5):
        tyre = Tyre(TRUTH.with_overrides(P=pressure))
        for x in np.linspace(0.005, 0.04, 10):
            d.append(x)
            F.append(tyre.solve_static(x, mu=0.0).vertical_load_N)
            P.append(pressure)
    return np.array(d), np.array(F), np.array(P)


def test_recovers_noise_free(synthetic):
    d, F, P = synthetic
    res = fit(FitData(d, F, inflation_pressure_Pa=P), BASE, NAMES)  # start: the default set's values
    assert res.converged
    for name in NAMES:
        assert res.params[name] == pytest.approx(TRUTH[name], rel=5e-3), name
        assert abs(res.params[name] / TRUTH[name] - 1) < 1e-6, name  # measured: ~1e-10
    assert res.rms < 1e-8


def test_noise_within_two_sigma(synthetic):
    """1 % multiplicative noise (fixed seed): every fitted value within its reported 2-sigma band.
    (A statistical check: with 4 parameters it holds for ~80 % of seeds; seed 1 is not selected for it,
    it is the first tried.)"""
    d, F, P = synthetic
    noisy = F * (1 + 0.01 * np.random.default_rng(1).standard_normal(F.size))
    res = fit(FitData(d, noisy, inflation_pressure_Pa=P), BASE, NAMES)
    assert res.converged
    for name, value, se in zip(res.names, res.values, res.standard_errors):
        assert abs(value - TRUTH[name]) <= 2 * se, (name, value, TRUTH[name], se)
    assert 0.003 < res.rms < 0.02  # measured 0.0053 (seed 1)


def test_toml_loads_with_base(tmp_path, synthetic):
    d, F, P = synthetic
    res = fit(FitData(d[:10], F[:10]), TRUTH.with_overrides(P=1.5e5, k_r=2e6), ["k_r"], max_iter=20)
    base = tmp_path / "base.toml"
    base.write_text(BASE.with_overrides(P=1.5e5).to_toml())
    out = tmp_path / "fitted.toml"
    out.write_text(res.to_toml(str(base)))
    loaded = load_parameters(out)
    assert loaded.k_r == pytest.approx(res.params.k_r, rel=1e-15)
    assert "base =" in out.read_text()


def test_unidentifiable_warning():
    """Only 2 points at one pressure for 2 strongly coupled parameters: a warning, not a silent fit."""
    d = np.array([0.01, 0.02])
    F = np.array([Tyre(TRUTH).solve_static(x, mu=0.0).vertical_load_N for x in d])
    res = fit(FitData(d, F), BASE, ["k_r", "k_tread_r", "E"], max_iter=10)
    assert any("standard errors are not defined" in w or "cannot" in w or "poorly" in w for w in res.warnings)


@pytest.mark.parametrize("text, match", [
    ("deflection_m\n0.01\n", "missing column\\(s\\) vertical_load_N"),
    ("deflection_m,vertical_load_N\n0.01,abc\n", "line 2, column vertical_load_N: 'abc' is not a number"),
    ("deflection_m,vertical_load_N\n0.01,-5\n", "vertical_load_N = -5 in data row 1 is out of range"),
    ("deflection_m,vertical_load_N\n0.01\n", "line 2: 1 fields"),
    ("", "empty"),
])
def test_bad_data(tmp_path, text, match):
    path = tmp_path / "data.csv"
    path.write_text(text)
    with pytest.raises(ParameterError, match=match):
        read_data(path)


def test_ignored_columns_noted(tmp_path):
    path = tmp_path / "data.csv"
    path.write_text("deflection_m,vertical_load_N,temperature_C\n0.01,1000,20\n")
    assert read_data(path).notes == ["ignored column(s): temperature_C"]


@pytest.mark.parametrize("name, match", [("kr", "unknown parameter 'kr'"), ("rho", "no effect on the static"),
                                         ("n_nodes", "integer"), ("l_string", "linear sidewall")])
def test_bad_names(name, match):
    with pytest.raises(ParameterError, match=match):
        fit(FitData([0.01], [1000.0]), BASE, [name])
