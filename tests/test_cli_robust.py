"""CLI robustness (issue 12 rows 1, 2, 6): output paths checked before any solving, one-line errors with
exit status 2 (1 for an internal bug), Ctrl-C -> "interrupted" and 130, no partial output files."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from casadi_tyre import plotting, progress
from casadi_tyre.cli import main
from casadi_tyre.simulation import Tyre

ROOT = Path(__file__).resolve().parents[1]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def no_solve(monkeypatch):
    """Fail the test if a solver is reached; returns the list of attempted calls."""
    calls = []

    def refuse(name):
        def call(*args, **kwargs):
            calls.append(name)
            raise AssertionError(f"{name} called")
        return call

    monkeypatch.setattr(Tyre, "solve_static", refuse("solve_static"))
    monkeypatch.setattr(Tyre, "run_transient", refuse("run_transient"))
    monkeypatch.setattr(Tyre, "__init__", refuse("Tyre"))
    return calls


def one_line_error(err, *fragments):
    assert err.startswith("casadi-tyre: error: ") and err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, (fragment, err)


@pytest.mark.parametrize("command", [["static", "--deflection", "0.03"], ["transient", "--deflection", "0.03"]])
def test_row1_bad_output_paths_fail_before_solving(capsys, tmp_path, no_solve, command):
    a_file = tmp_path / "somefile"
    a_file.write_text("x")
    (tmp_path / "out.png").mkdir()
    cases = [
        (["--plot", "/nonexistent/dir/x.png"], ["--plot", "'/nonexistent/dir' does not exist"]),
        (["--csv", tmp_path], ["--csv", "is a directory"]),
        # unwritable: a directory under a regular file (root ignores permission bits, not this)
        (["--csv", a_file / "x.csv"], ["--csv", "is a file, not a directory"]),
        (["--plot", tmp_path / "x.xyz"], ["--plot", "unknown plot format '.xyz'", ".png", ".pdf", ".svg"]),
        (["--plot", tmp_path / "out"], ["--plot", "out.png", "is a directory"]),  # the .png appended
        (["--plot", ""], ["--plot", "is empty"]),
    ]
    for extra, fragments in cases:
        start = time.perf_counter()
        code, out, err = run(capsys, *command, *extra)
        assert time.perf_counter() - start < 1.0
        assert code == 2 and out == ""
        one_line_error(err, *fragments)
    assert no_solve == []


def test_row1_immutable_directory(capsys, tmp_path, no_solve):
    """A really unwritable directory, also for root: chattr +i (skipped where chattr is not supported)."""
    import shutil

    locked = tmp_path / "locked"
    locked.mkdir()
    chattr = shutil.which("chattr")
    if not chattr or subprocess.run([chattr, "+i", str(locked)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i not available here")
    try:
        code, out, err = run(capsys, "static", "--deflection", "0.03", "--csv", locked / "x.csv")
    finally:
        subprocess.run([chattr, "-i", str(locked)], check=True)
    assert code == 2 and out == "" and no_solve == []
    one_line_error(err, "--csv", "cannot write in the directory", "Operation not permitted")


def test_row1_unwritable_directory(capsys, tmp_path, no_solve, monkeypatch):
    """A directory that refuses new files (read-only mount, chattr +i, no permission for a normal user):
    the check creates and removes a probe file, so it is emulated by refusing that creation."""
    import tempfile

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    code, out, err = run(capsys, "static", "--deflection", "0.03", "--csv", tmp_path / "x.csv")
    assert code == 2 and no_solve == []
    one_line_error(err, "--csv", "cannot write in the directory", "Permission denied")


def test_bench_and_modes_outputs_checked_first(capsys, tmp_path):
    # bench: the output error comes before the (missing) input is even read
    code, _, err = run(capsys, "bench", tmp_path / "missing.json", "--markdown", "/nonexistent/r.md")
    assert code == 2
    one_line_error(err, "--markdown", "does not exist")
    code, _, err = run(capsys, "bench", tmp_path / "missing.json", "--plot", tmp_path / "s.bmpx")
    one_line_error(err, "--plot", "unknown plot format")
    code, _, err = run(capsys, "modes", "--plot", tmp_path / "m.doc")
    assert code == 2
    one_line_error(err, "--plot", "unknown plot format '.doc'")


def test_row2_plot_without_suffix_names_the_written_file(capsys, tmp_path):
    code, out, _ = run(capsys, "modes", "--plot", tmp_path / "xnoext")
    assert code == 0
    written = tmp_path / "xnoext.png"
    assert f"plot written to {written}\n" in out
    assert written.read_bytes()[:4] == b"\x89PNG" and not (tmp_path / "xnoext").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["xnoext.png"]  # no temporary left


def test_other_plot_formats(capsys, tmp_path):
    code, out, _ = run(capsys, "modes", "--plot", tmp_path / "m.svg")
    assert code == 0 and (tmp_path / "m.svg").read_text().lstrip().startswith("<?xml")
    code, out, _ = run(capsys, "modes", "--plot", tmp_path / "m.PDF")
    assert code == 0 and (tmp_path / "m.PDF").read_bytes()[:4] == b"%PDF"


@pytest.mark.parametrize("exc, status, fragments", [
    (RuntimeError(".../casadi/core/function_internal.hpp:1294: Error in Function::call for 'solver'\n"
                  "   [IpoptInterface] at .../casadi/core/nlpsol.cpp:22:\n  something broke"), 2,
     ["error: the numerical back end (CasADi) failed", "Error in Function::call for 'solver'", "something broke"]),
    (OSError(28, "No space left on device", "/data/out.csv"), 2, ["error: /data/out.csv: No space left on device"]),
    (MemoryError(), 2, ["error: the numerical back end (CasADi) failed"]),
    (TypeError("unsupported operand"), 1,
     ["internal error (a bug in casadi_tyre", "TypeError: unsupported operand", "CASADI_TYRE_DEBUG=1"]),
])
def test_every_failure_is_one_line(capsys, monkeypatch, exc, status, fragments):
    def fail(*args, **kwargs):
        raise exc

    monkeypatch.setattr(Tyre, "solve_static", fail)
    monkeypatch.delenv("CASADI_TYRE_DEBUG", raising=False)
    code, out, err = run(capsys, "static", "--deflection", "0.02", "--f-cut", "200")
    assert code == status and out == ""
    assert err.startswith("casadi-tyre: ") and err.count("\n") == 1 and "Traceback" not in err
    assert ".cpp:" not in err and ".hpp:" not in err
    for fragment in fragments:
        assert fragment in err


def test_debug_env_shows_traceback(capsys, monkeypatch):
    def fail(*args, **kwargs):
        raise TypeError("unsupported operand")

    monkeypatch.setattr(Tyre, "solve_static", fail)
    monkeypatch.setenv("CASADI_TYRE_DEBUG", "1")
    code, _, err = run(capsys, "static", "--deflection", "0.02", "--f-cut", "200")
    assert code == 1 and "Traceback" in err and err.rstrip().splitlines()[-1].startswith("casadi-tyre: internal error")


def test_row6_ctrl_c_in_a_solve(capsys, monkeypatch, tmp_path):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(Tyre, "run_transient", interrupted)
    code, out, err = run(capsys, "transient", "--deflection", "0.02", "--f-cut", "200",
                         "--csv", tmp_path / "h.csv", "--plot", tmp_path / "h.png")
    assert (code, out, err) == (130, "", "casadi-tyre: interrupted\n")
    assert list(tmp_path.iterdir()) == []


def test_row6_ctrl_c_turned_into_an_error_still_counts(capsys, monkeypatch):
    """CasADi may catch the interrupt and raise its own error: the SIGINT seen by the CLI decides."""
    def swallowed(*args, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
        except KeyboardInterrupt:
            raise RuntimeError("Error in Function::call for 'solver': KeyboardInterrupt") from None
        raise AssertionError("SIGINT did not arrive")

    monkeypatch.setattr(Tyre, "solve_static", swallowed)
    code, out, err = run(capsys, "static", "--deflection", "0.02", "--f-cut", "200")
    assert (code, out, err) == (130, "", "casadi-tyre: interrupted\n")
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_row6_ctrl_c_swallowed_as_a_warning_stops_at_the_next_step(capsys, monkeypatch, tmp_path):
    """CasADi may also turn the interrupt into a mere warning inside IPOPT and go on (seen in the
    subprocess test under load: the path then ran to its end and exited 0). The SIGINT handler's request
    makes the next progress update raise it again: the 12-increment path stops after its second."""
    from casadi_tyre.solvers.ipopt_path import IpoptPath

    original, calls = IpoptPath._increment, []

    def increment(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:  # the handler ran, CasADi swallowed its KeyboardInterrupt
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1.0)
            except KeyboardInterrupt:
                pass
        return original(self, *args, **kwargs)

    monkeypatch.setattr(IpoptPath, "_increment", increment)
    code, out, err = run(capsys, "static", "--deflection", "0.03", "--f-cut", "200", "--increments", "12",
                         "--csv", tmp_path / "p.csv")
    assert (code, out, err.splitlines()[-1]) == (130, "", "casadi-tyre: interrupted")
    assert len(calls) == 2 and list(tmp_path.iterdir()) == []
    assert not progress._interrupt["requested"]  # withdrawn when the command ends


def test_row6_ctrl_c_while_writing_leaves_no_partial_file(capsys, monkeypatch, tmp_path):
    def half_written(result, path):
        Path(path).write_bytes(b"\x89PNG half")
        raise KeyboardInterrupt

    monkeypatch.setattr(plotting, "plot_static", half_written)
    code, out, err = run(capsys, "static", "--deflection", "0.01", "--f-cut", "200", "--mu", "0",
                         "--csv", tmp_path / "p.csv", "--plot", tmp_path / "p.png")
    assert (code, out, err) == (130, "", "casadi-tyre: interrupted\n")
    assert list(tmp_path.iterdir()) == []  # neither the CSV written before nor the half plot


def test_existing_output_is_replaced_whole(capsys, tmp_path):
    target = tmp_path / "p.csv"
    target.write_text("old content\n")
    code, out, _ = run(capsys, "static", "--deflection", "0.01", "--f-cut", "200", "--mu", "0", "--quiet",
                       "--csv", target)
    assert code == 0 and target.read_text().startswith("x_m,") and f"written to {target}" in out
    assert [p.name for p in tmp_path.iterdir()] == ["p.csv"]


def _interrupt_when_running(argv, marker, tmp_path):
    """Start the CLI, wait until its progress bar shows that ``marker`` runs, send SIGINT."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "CASADI_TYRE_CACHE": str(tmp_path / "cache")}
    proc = subprocess.Popen([sys.executable, "-m", "casadi_tyre", *argv], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    seen, chunks = threading.Event(), []

    def read():
        for chunk in iter(lambda: proc.stderr.read1(4096), b""):
            chunks.append(chunk)
            if marker in b"".join(chunks):
                seen.set()
        seen.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    assert seen.wait(120), "no progress shown"
    assert proc.poll() is None, b"".join(chunks).decode()
    sent = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    out = proc.stdout.read()
    proc.wait(30)
    reader.join(5)
    return proc.returncode, out.decode(), b"".join(chunks).decode(), time.perf_counter() - sent


@pytest.mark.parametrize("argv, marker", [
    (["transient", "--deflection", "0.03", "--f-cut", "200", "--no-compile", "--hold-time", "5"], b"transient"),
    (["static", "--deflection", "0.03", "--increments", "400"], b"static path"),  # inside IPOPT most of the time
])
def test_row6_sigint_subprocess(tmp_path, argv, marker):
    code, out, err, after = _interrupt_when_running([*argv, "--csv", "out.csv", "--plot", "out.png"], marker,
                                                    tmp_path)
    assert code == 130, err
    assert err.rstrip().splitlines()[-1].endswith("casadi-tyre: interrupted") and "Traceback" not in err
    assert out == "" and after < 10
    assert not any(p.name.startswith(("out", ".out")) for p in tmp_path.iterdir())


def test_progress_on_stderr_quiet_and_json_silence_it(capsys, monkeypatch):
    monkeypatch.setattr(progress, "DELAY_S", 0.0)
    argv = ["static", "--deflection", "0.01", "--f-cut", "1000", "--increments", "4"]  # the uniform IPOPT path
    code, out, err = run(capsys, *argv)
    assert code == 0 and "static path (linear" in err and "4/4 increments" in err
    assert "increments [" not in out and "%|" not in out
    for flag in ("--quiet", "--json"):
        code, out, err = run(capsys, *argv, flag)
        assert code == 0 and err == ""
    code, out, err = run(capsys, "transient", "--deflection", "0.01", "--f-cut", "200", "--hold-time", "0.01",
                         "--no-compile")
    assert code == 0 and "transient (integrator)" in err and "60/60 ms simulated" in err and "%|" not in out
    code, out, err = run(capsys, "transient", "--deflection", "0.01", "--f-cut", "200", "--hold-time", "0.01",
                         "--no-compile", "--quiet")
    assert code == 0 and err == ""


def test_quick_solves_show_no_bar(capsys):
    code, out, err = run(capsys, "static", "--deflection", "0.01", "--f-cut", "1000", "--mu", "0")
    assert code == 0 and err == ""  # one 40 ms NLP: below progress.DELAY_S


def test_help_shows_ranges_and_set_defaults(capsys):
    with pytest.raises(SystemExit) as done:
        main(["static", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert done.value.code == 0
    assert "the parameter set's mu, 1 for tsotras2009" in out and "valid range [0, 5]" in out
    assert "half the rim-to-belt gap (R - R_w)/2 = 0.055 m for tsotras2009" in out
    assert "radial n = 1 mode" in out and "88.0 Hz for tsotras2009" in out
    assert "valid range [1, 1000]" in out and "--quiet" in out
    with pytest.raises(SystemExit):
        main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "130 interrupted" in out and "params" in out


def test_row6_sigint_during_compile(tmp_path):
    """Ctrl-C in a terminal reaches the whole foreground group: the C compiler and the CLI."""
    if not Path("/proc/self/task").exists():
        pytest.skip("needs /proc to find the compiler process")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "CASADI_TYRE_CACHE": str(tmp_path / "cache")}
    proc = subprocess.Popen([sys.executable, "-m", "casadi_tyre", "transient", "--deflection", "0.02", "--f-cut",
                             "200", "--csv", "out.csv"], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    children, deadline = [], time.time() + 120
    while not children and time.time() < deadline and proc.poll() is None:
        path = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
        children = path.read_text().split() if path.exists() else []
        time.sleep(0.02)
    if not children:
        proc.kill()
        pytest.skip("no compiler process seen (no C compiler?)")
    for pid in [proc.pid, *map(int, children)]:
        try:
            os.kill(pid, signal.SIGINT)
        except ProcessLookupError:
            pass
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err.endswith("casadi-tyre: interrupted\n") and "Traceback" not in err, err
    assert out == "" and not (tmp_path / "out.csv").exists()


def test_warnings_are_one_line(capsys, monkeypatch):
    import warnings

    def warn_then_fail(*args, **kwargs):
        warnings.warn("no C compiler found (set CC): running on CasADi's virtual machine, which is slower",
                      RuntimeWarning, stacklevel=2)
        from casadi_tyre import SolverError
        raise SolverError("IPOPT did not converge (status Maximum_Iterations_Exceeded)")

    monkeypatch.setattr(Tyre, "solve_static", warn_then_fail)
    code, out, err = run(capsys, "static", "--deflection", "0.02", "--f-cut", "200")
    assert code == 2 and out == ""
    assert err.splitlines() == ["casadi-tyre: warning: no C compiler found (set CC): running on CasADi's virtual "
                                "machine, which is slower",
                                "casadi-tyre: error: IPOPT did not converge (status Maximum_Iterations_Exceeded)"]


def test_verbose_static_keeps_stdout_json(capsys):
    code, out, err = run(capsys, "static", "--deflection", "0.01", "--f-cut", "1000", "--increments", "4",
                         "--verbose", "1", "--json")
    assert code == 0 and json.loads(out)["solver"]["increments"] == 4 and "fixed point 1" in err
    # mu = 1 by default: the exact friction path reports its events on stderr
    code, out, err = run(capsys, "static", "--deflection", "0.01", "--f-cut", "1000", "--verbose", "1", "--json")
    assert code == 0 and json.loads(out)["solver"]["method"] == "newton-path" and "path event at d" in err
