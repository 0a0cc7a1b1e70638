"""Progress bars: off by default in the library, on stderr (never stdout) when asked for."""

import pytest

from casadi_tyre import Tyre, progress


@pytest.fixture(scope="module")
def tyre():
    return Tyre(modes=1000.0)


@pytest.fixture(autouse=True)
def no_delay(monkeypatch):
    monkeypatch.setattr(progress, "DELAY_S", 0.0)


def test_library_is_silent_unless_asked(capsys, tyre):
    tyre.solve_static(0.01, mu=1.0, increments=4)
    tyre.run_transient(0.01, ramp_time=0.02, hold_time=0.0, mu=1.0, compile=False)
    assert capsys.readouterr() == ("", "")
    static = tyre.solve_static(0.01, mu=1.0, increments=4, progress=True)  # the uniform IPOPT path's bar
    out, err = capsys.readouterr()
    assert out == "" and "static path (linear" in err and "4/4 increments" in err
    assert static.solver.increments == 4
    tyre.run_transient(0.01, ramp_time=0.02, hold_time=0.0, mu=1.0, compile=False, progress=True)
    out, err = capsys.readouterr()
    assert out == "" and "transient (integrator)" in err and "20/20 ms simulated" in err


def test_reporting_context_and_explicit_switch(capsys, tyre):
    with progress.reporting(True):
        assert progress.active()
        tyre.solve_static(0.005, mu=1.0, increments=3)  # progress=None: follows the block
        with progress.reporting(None):
            assert progress.active()
        tyre.solve_static(0.005, mu=1.0, increments=2, progress=False)
    assert not progress.active()
    out, err = capsys.readouterr()
    assert out == "" and "3/3 increments" in err and "/2 increments" not in err
    with progress.bar(3, "forced", enabled=True) as shown:
        shown.update(3)
    with progress.bar(3, "hidden", enabled=False) as shown:
        shown.update(3)
    err = capsys.readouterr().err
    assert "forced: 100%" in err and "hidden" not in err
