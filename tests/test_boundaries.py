"""Boundaries of the inputs (issue 12 rows 3, 7, 8; no radial mode; d = 0 as first touch)."""

import json
import math

import numpy as np
import pytest

from casadi_tyre import ModalBasis, ParameterError, Tyre, load_parameters, ring_modes, select_modes
from casadi_tyre.cli import main
from casadi_tyre.model import TyreModel
from casadi_tyre.ring import bound_text
from casadi_tyre.solvers.static import NO_CONTACT

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings, strategies as st  # noqa: E402


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def balance(result):
    """|wheel force - sum of contact forces| relative to the load."""
    contact = np.array([result.horizontal_force_N, result.vertical_load_N])
    return float(np.abs(result.wheel_force_N - contact).max() / max(result.vertical_load_N, 1e-9))


# --- row 7: the printed deflection limit is the enforced one ----------------------------------------

def test_row7_cli_deflection_at_the_printed_limit_is_accepted(capsys):
    code, out, err = run(capsys, "static", "--deflection", "0.055", "--f-cut", "200", "--mu", "0", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["deflection_m"] == 0.055 and data["vertical_load_N"] > 0


def test_row7_cli_above_the_limit_names_the_printed_range(capsys):
    code, _, err = run(capsys, "static", "--deflection", "0.0551", "--f-cut", "200")
    assert code == 2
    assert "valid range is [0, 0.055] m" in err


def test_deflection_limit_default_set(params):
    model = TyreModel(params, "linear", 200.0)
    assert 0.5 * (0.3 - 0.19) < 0.055  # the round-off that made the printed bound fail
    assert model.max_deflection_text == "0.055"
    assert model.check_deflection(0.055) == 0.055
    assert model.check_deflection(model.max_deflection) == model.max_deflection
    for bad in (0.055 * (1 + 1e-9), 0.0550001, -1e-300, math.nan, math.inf, "x"):
        with pytest.raises(ParameterError, match=r"valid range is \[0, 0.055\] m"):
            model.check_deflection(bad)


@settings(max_examples=200, deadline=None)
@given(R=st.floats(0.2, 0.5), fraction=st.floats(0.05, 0.8))
def test_printed_deflection_limit_is_accepted_and_just_above_is_not(R, fraction):
    gap = fraction * R
    params = load_parameters().with_overrides(R=R, R_w=R - gap, l_string=gap * 1.2, n_nodes=16)
    model = TyreModel.__new__(TyreModel)  # only the limit is needed: no basis, no kernels
    model.params = params
    printed = float(model.max_deflection_text)
    assert abs(printed / model.max_deflection - 1) < 1e-11  # physically the same limit
    assert model.check_deflection(printed) == printed
    with pytest.raises(ParameterError) as err:
        model.check_deflection(printed * (1 + 1e-10))
    assert f"[0, {model.max_deflection_text}] m" in str(err.value)


# --- row 8: the printed lowest cut-off is accepted ----------------------------------------------------

def test_row8_cli_cut_off_below_the_lowest_mode_prints_an_accepted_bound(capsys):
    code, _, err = run(capsys, "modes", "--f-cut", "64.4")
    assert code == 2
    assert "valid range is f_cut >= 64.41 Hz" in err
    code, out, err = run(capsys, "modes", "--f-cut", "64.41")  # the printed bound lists the rotation mode
    assert code == 0 and "rotation" in out
    assert "warning" in err and "keeps no radial mode" in err  # listing works, solving would not


@given(f=st.floats(1.0, 1e5))
def test_bound_text_rounds_towards_the_accepted_side(f):
    assert float(bound_text(f, "above")) >= f
    assert float(bound_text(f, "below")) <= f
    assert abs(float(bound_text(f, "above")) / f - 1) < 1e-3  # 4 significant digits


def test_lowest_mode_bound_is_accepted(params):
    modes = ring_modes(params)
    lowest = min(m.frequency_hz for m in modes)
    with pytest.raises(ParameterError) as err:
        select_modes(modes, 64.4)
    printed = float(str(err.value).split("f_cut >= ")[1].split(" Hz")[0])
    assert printed >= lowest and printed - lowest < 0.01
    # the lowest mode and breathing, which a cut-off keeps unless told (keep_breathing=False)
    assert [m.key for m in select_modes(modes, printed)] == [(0, "rotation"), (0, "tangential")]
    assert [m.key for m in select_modes(modes, printed, keep_breathing=False)] == [(0, "rotation")]


# --- a selection without radial mode ------------------------------------------------------------------

def test_no_radial_mode_is_an_error_naming_the_n1_cut_off(params):
    f1 = next(m.frequency_hz for m in ring_modes(params) if m.key == (1, "radial"))
    cut = bound_text(f1, "above")
    assert cut == "87.97"
    for f_cut in (64.41, 65.0, 87.95):  # the rotation mode (64.4 Hz) and breathing (kept by a cut-off)
        with pytest.raises(ParameterError) as err:
            Tyre(params, modes=f_cut)
        assert "keeps no radial mode (only (0, rotation), (0, tangential))" in str(err.value)
        assert f"f_cut >= {cut} Hz" in str(err.value)
    # the named cut-off works and keeps n = 1 radial
    assert (1, "radial") in {m.key for m in Tyre(params, modes=float(cut)).model.basis.modes}


def test_string_sidewall_lowest_mode_is_radial(params):
    """Without the radial foundation n = 1 radial is the lowest mode: any valid cut-off keeps it."""
    modes = ring_modes(params, "string")
    lowest = min(modes, key=lambda m: m.frequency_hz)
    assert lowest.key == (1, "radial")
    basis = Tyre(params, sidewall="string", modes=float(bound_text(lowest.frequency_hz, "above"))).model.basis
    assert {m.key for m in basis.modes} == {(1, "radial"), (0, "tangential")}  # breathing kept by the cut-off
    with pytest.raises(ParameterError, match="keeps no radial mode"):
        Tyre(params, sidewall="string", modes=[(0, "rotation")])


def test_no_radial_mode_in_an_explicit_list(params):
    with pytest.raises(ParameterError, match=r"explicit mode list keeps no radial mode.*\(1, 'radial'\)"):
        Tyre(params, modes=[(0, "tangential"), (0, "rotation")])
    assert ModalBasis(params, selection=[(0, "tangential")]).radial_problem  # the basis itself lists fine


@pytest.mark.parametrize("command", ["static", "transient"])
def test_cli_f_cut_65_is_an_error_for_solves(command, capsys):
    code, out, err = run(capsys, command, "--deflection", "0.03", "--f-cut", "65")
    assert code == 2 and out == ""
    assert "f_cut = 65 Hz keeps no radial mode" in err and "f_cut >= 87.97 Hz" in err


def test_cli_modes_f_cut_65_lists_with_a_warning(capsys):
    code, out, err = run(capsys, "modes", "--f-cut", "65", "--json")
    assert code == 0
    assert [r["name"] for r in json.loads(out)["modes"]] == ["rotation", "breathing"]
    assert err.startswith("casadi-tyre: warning:") and "87.97 Hz" in err


# --- row 3: small n_nodes (odd: the window covers the whole belt) -----------------------------------------

@pytest.mark.parametrize("n_nodes", [9, 11, 13, 15, 17])
def test_row3_cli_static_small_odd_n_nodes(n_nodes, capsys):
    code, out, err = run(capsys, "static", "--deflection", "0.03", "--set", f"n_nodes={n_nodes}", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["vertical_load_N"] > 0 and data["solver"]["status"] in ("Solve_Succeeded", "Path_Converged")  # mu = 1: the exact path
    wheel = np.array(data["wheel_force_N"])
    assert abs(wheel[1] - data["vertical_load_N"]) <= 1e-6 * data["vertical_load_N"]


@pytest.mark.parametrize("n_nodes", [9, 17])
def test_row3_cli_transient_small_odd_n_nodes(n_nodes, capsys):
    code, out, err = run(capsys, "transient", "--deflection", "0.02", "--set", f"n_nodes={n_nodes}",
                         "--ramp-time", "0.02", "--hold-time", "0.03", "--no-compile", "--json")
    assert code == 0, err
    assert json.loads(out)["vertical_load_N"] > 0


@pytest.mark.parametrize("sidewall", ["linear", "string"])
@pytest.mark.parametrize("n_nodes", [8, 9, 10, 11, 13, 17])
def test_small_n_nodes_physics(n_nodes, sidewall, params):
    tyre = Tyre(params.with_overrides(n_nodes=n_nodes), sidewall=sidewall)
    loads = []
    for d in (0.01, 0.02, 0.03):
        for mu in (0.0, 1.0):
            r = tyre.solve_static(d, mu=mu)
            c = r.contact
            assert balance(r) < 1e-6
            assert np.all(np.isfinite(c.force_y_N)) and c.force_y_N.min() >= -1e-9 * c.force_y_N.max()
            assert np.all(np.abs(c.force_x_N) <= mu * c.force_y_N + 1e-9 * c.force_y_N.max())
            if mu == 1.0:
                loads.append(r.vertical_load_N)
    assert loads[0] > 0 and np.all(np.diff(loads) > 0)


def test_small_odd_n_nodes_transient_settles_to_static(params):
    tyre = Tyre(params.with_overrides(n_nodes=9), modes="complete")
    run_ = tyre.run_transient(0.02, ramp_time=0.05, hold_time=0.1, mu=0.0, compile=False, progress=False)
    static = tyre.solve_static(0.02, mu=0.0)
    assert run_.final.vertical_load_N == pytest.approx(static.vertical_load_N, rel=2.5e-5)  # measured 9.1e-6
    assert not tyre.transient_solver(compile=False).window_problem(run_)


# --- d = 0: first touch, no contact -------------------------------------------------------------------

@pytest.mark.parametrize("sidewall", ["linear", "string"])
@pytest.mark.parametrize("mu", [0.0, 1.0])
def test_zero_deflection_is_the_inflated_state_without_contact(sidewall, mu, params, tmp_path):
    tyre = Tyre(params, sidewall=sidewall, modes=1000.0)
    r = tyre.solve_static(0.0, mu=mu)
    assert r.vertical_load_N == 0.0 and r.horizontal_force_N == 0.0
    assert r.contact_length_m == 0.0
    assert r.peak_pressure_vertical_Pa == 0.0 and r.peak_pressure_horizontal_Pa == 0.0
    assert not r.contact.in_contact.any() and set(r.contact.state) == {"free"}
    assert r.solver.status == NO_CONTACT == "no contact"
    assert (r.solver.iterations, r.solver.nlp_solves, r.solver.increments) == (0, 0, 0)
    np.testing.assert_array_equal(r.eta, tyre.model.inflated.eta)
    assert np.abs(r.wheel_force_N).max() < 1e-9 * params.P * params.b * params.R  # the ring is in balance
    assert r.contact.gap_m.min() >= 0 and r.contact.gap_m.min() < 1e-12  # the lowest tip just touches
    data = json.loads(json.dumps(r.to_dict()))
    assert data["contact"]["x_m"] == [] and data["vertical_load_N"] == 0.0
    assert all(math.isfinite(v) for v in (data["contact_length_m"], data["peak_pressure_vertical_Pa"]))
    path = r.to_csv(tmp_path / "p.csv")
    assert path.read_text().strip().count("\n") == 0  # the header only


def test_zero_deflection_cli(capsys):
    code, out, err = run(capsys, "static", "--deflection", "0", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["vertical_load_N"] == 0.0 and data["solver"]["status"] == "no contact"
    assert data["solver"]["increments"] == 0 and data["solver"]["iterations"] == 0


def test_small_positive_deflection_still_solves(params):
    """The no-contact shortcut is d = 0 only: 1 micrometre already carries a (small) load."""
    tyre = Tyre(params, modes=1000.0)
    r = tyre.solve_static(1e-6, mu=0.0)
    assert r.solver.status == "Newton_Converged" and r.vertical_load_N > 0
    assert r.vertical_load_N < tyre.solve_static(1e-5, mu=0.0).vertical_load_N


@pytest.mark.parametrize("method", ["integrator", "stepper"])
def test_zero_deflection_transient_holds_the_inflated_state(method, params):
    tyre = Tyre(params, modes=200.0)
    run_ = tyre.run_transient(0.0, ramp_time=0.01, hold_time=0.01, mu=1.0, method=method, compile=False,
                              progress=False)
    assert np.all(run_.vertical_load_N == 0.0)
    assert sum(run_.events.values()) == 0
    np.testing.assert_allclose(run_.final.eta, tyre.model.inflated.eta, rtol=0, atol=1e-12)
    assert run_.final.contact_length_m == 0.0 and run_.final.peak_pressure_vertical_Pa == 0.0
    json.dumps(run_.to_dict())
