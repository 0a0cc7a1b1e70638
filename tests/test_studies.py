"""The studies double as regression tests of the paper's trends (MODEL.md section 8).

The fast one runs by default; every study runs in the slow step (pytest -m slow), as `python -m studies`.
"""

import importlib
import sys
from pathlib import Path

import pytest

STUDIES = Path(__file__).resolve().parent.parent / "studies"
NAMES = sorted(p.stem for p in STUDIES.glob("fig*.py"))


@pytest.fixture(autouse=True)
def studies_on_path(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(STUDIES))
    monkeypatch.setenv("CASADI_TYRE_STUDIES_OUTPUT", str(tmp_path))
    for name in ["_common", *NAMES]:
        sys.modules.pop(name, None)


def run(name, tmp_path):
    checks = importlib.import_module(name).main()
    assert checks and all(ok for ok, _ in checks)
    assert any(tmp_path.glob("*.png")) and any(tmp_path.glob("*.csv"))


def test_modes_and_cut_off_table(tmp_path):
    run("fig01_table1_modes", tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in NAMES if n != "fig01_table1_modes"])
def test_study(name, tmp_path):
    run(name, tmp_path)


def test_every_figure_group_has_a_study():
    groups = {"fig01", "fig06", "fig09", "fig11", "fig12", "fig13", "fig16", "fig17", "fig18", "fig20", "fig22"}
    new = {"fig_static_correction", "fig_px_tread_depth"}  # studies beyond the paper's figures (issue 10)
    assert groups == {n[:5] for n in NAMES if n not in new} and new <= set(NAMES)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["rolling_fx_slip", "rolling_contact", "rolling_resistance_speed", "rolling_cleat"])
def test_rolling_study(name, tmp_path):
    # 20-70 s each on a shared core (issue 11): F_x(K) with the brush model, the contact while rolling, F_r(V),
    # the cleat run-over (transient)
    sys.modules.pop(name, None)
    run(name, tmp_path)


def test_fig14_closed_form_string_stiffness():
    """The Fig. 14 study's closed-form string stiffness (its own bisection on MODEL.md 3's chord equation)
    against a central difference of the library's string kernel (half opening angle, Newton in the graph):
    two codes for the same formula, at the three string lengths of the study."""
    import numpy as np

    from casadi_tyre import Tyre

    fig = importlib.import_module("fig13_15_pressure_string")
    for l_string in fig.L_STRINGS:
        tyre = Tyre(sidewall="string", overrides={"l_string": l_string})
        p, model = tyre.params, tyre.model
        u0 = model.inflated.u_r0
        h = 1e-7
        force = [float(model.string([u0 + s, 0.0], model.p)[4]) for s in (h, -h)]
        kernel = (force[0] - force[1]) / (2 * h) / (2 * np.pi * p.R / p.n_nodes)
        closed = fig.string_stiffness(p, l_string, p.R + u0 - p.R_w)
        assert abs(closed / kernel - 1) < 3e-9  # measured 3e-11 to 4e-10 (h = 1e-7: the differences' round-off)


@pytest.mark.slow
def test_kinematics_table_reference_loads():
    # 34 s: the frictionless loads of both kinematics at 30 / 50 mm against KINEMATICS.md 4's own solver
    sys.modules.pop("kinematics_table", None)
    checks = importlib.import_module("kinematics_table").main_check()
    assert len(checks) == 4 and all(ok for ok, _ in checks)
