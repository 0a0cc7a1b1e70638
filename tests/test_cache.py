"""The compiled-code cache (casadi_tyre.codegen): checked before loading, rebuilt when corrupt, falls
back to a temporary folder or the virtual machine (issue 12, rows 4 and 5)."""

import hashlib
import json
import shutil
import tempfile
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from casadi_tyre import codegen
from casadi_tyre.cli import main
from casadi_tyre.solvers import clear_caches

pytestmark = pytest.mark.skipif(codegen.compiler() is None, reason="needs a C compiler")


def functions():
    x = ca.SX.sym("x", 3)
    return [ca.Function("cache_probe", [x], [ca.sin(x) * ca.exp(-x[0]) + ca.sumsqr(x)])]


ARG = np.array([0.3, -1.2, 2.5])


def reference():
    return np.asarray(functions()[0](ARG)).ravel()  # virtual machine: the independent value


def run(cache: Path, monkeypatch):
    monkeypatch.setenv("CASADI_TYRE_CACHE", str(cache))
    out = codegen.compile_functions("probe", functions())
    return out, np.asarray(out.functions["cache_probe"](ARG)).ravel()


@pytest.fixture
def clean(tmp_path, monkeypatch):
    """A clean build in its own folder: (library path, bytes). Other tests write corrupt copies of it
    into other folders, so that no corrupt file is ever at a path this process has loaded."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a clean build warns about nothing
        out, value = run(tmp_path / "clean", monkeypatch)
    assert out.compiled and not out.cached
    np.testing.assert_allclose(value, reference(), rtol=1e-14)
    library = Path(out.library)
    return library, library.read_bytes()


def test_the_test_session_uses_a_temporary_cache(session_cache):
    """pytest never writes into the user's real cache (tests/conftest.py)."""
    import os

    assert codegen.cache_dir() == Path(session_cache)
    real = Path(os.path.expanduser("~")) / ".cache" / "casadi_tyre"
    assert Path(session_cache) != real and real not in Path(session_cache).parents


def test_clean_build_writes_checksum_and_is_reused(clean, monkeypatch):
    library, data = clean
    stored = codegen.checksum_path(library).read_text().split()[0]
    assert stored == hashlib.sha256(data).hexdigest()
    assert codegen.verify(library) == ""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again, value = run(library.parent, monkeypatch)
    assert again.compiled and again.cached and again.library == str(library)
    np.testing.assert_allclose(value, reference(), rtol=1e-14)
    # no temporary files left behind
    assert sorted(p.name for p in library.parent.iterdir()) == sorted([library.name, library.stem + ".sha256"])


def corrupt(folder: Path, library: Path, content: bytes, checksum: str | None) -> Path:
    folder.mkdir()
    target = folder / library.name
    target.write_bytes(content)
    if checksum is not None:
        codegen.checksum_path(target).write_text(checksum)
    return target


@pytest.mark.parametrize("case", ["garbage", "truncated_half", "wrong_checksum", "no_checksum",
                                  "garbage_with_its_checksum", "empty"])
def test_corrupt_entry_is_removed_and_rebuilt(case, clean, tmp_path, monkeypatch):
    library, data = clean
    good_sum = hashlib.sha256(data).hexdigest()
    content, checksum = {
        "garbage": (b"\x7fELF garbage" * 100, good_sum),
        "truncated_half": (data[: len(data) // 2], good_sum),  # dlopen of this used to SIGBUS (exit 135)
        "wrong_checksum": (data, "0" * 64),
        "no_checksum": (data, None),
        "garbage_with_its_checksum": (b"not a library", hashlib.sha256(b"not a library").hexdigest()),
        "empty": (b"", good_sum),
    }[case]
    target = corrupt(tmp_path / "cache", library, content, checksum)
    with pytest.warns(RuntimeWarning, match=r"cache entry .* (checksum|does not load).*removed, rebuilding"):
        out, value = run(target.parent, monkeypatch)
    assert out.compiled and not out.cached and out.library == str(target)
    np.testing.assert_allclose(value, reference(), rtol=1e-14)
    assert codegen.verify(target) == "" and target.read_bytes() == data  # the same build, now verified


def test_cache_under_a_regular_file_falls_back_to_a_temporary_folder(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.warns(RuntimeWarning, match=r"cache folder .*file/cache is not usable.*temporary folder"):
        out, value = run(blocker / "cache", monkeypatch)
    assert out.compiled
    assert Path(out.library).parent == codegen._process_temp_dir()
    assert blocker.read_text() == "not a folder"
    np.testing.assert_allclose(value, reference(), rtol=1e-14)


def test_cache_that_is_a_regular_file_falls_back(tmp_path, monkeypatch):
    blocker = tmp_path / "cache"
    blocker.write_text("x")
    with pytest.warns(RuntimeWarning, match="is not usable"):
        out, value = run(blocker, monkeypatch)
    assert out.compiled
    np.testing.assert_allclose(value, reference(), rtol=1e-14)


@pytest.mark.parametrize("mode", [0o777, 0o775, 0o757])
def test_cache_writable_by_other_users_is_not_loaded(mode, clean, tmp_path, monkeypatch):
    """The cache holds code that is loaded: a folder others could write is not trusted, even when its
    entry verifies (an attacker could write both the library and its checksum)."""
    library, data = clean
    shared = tmp_path / "shared"
    shared.mkdir()
    shutil.copy(library, shared / library.name)
    shutil.copy(codegen.checksum_path(library), codegen.checksum_path(shared / library.name))
    shared.chmod(mode)
    with pytest.warns(RuntimeWarning, match="writable by other users.*not loaded.*temporary folder"):
        out, value = run(shared, monkeypatch)
    assert out.compiled and Path(out.library).parent == codegen._process_temp_dir()
    np.testing.assert_allclose(value, reference(), rtol=1e-14)


def test_new_cache_folder_is_private(tmp_path, monkeypatch):
    out, _ = run(tmp_path / "new" / "cache", monkeypatch)
    assert out.compiled and (tmp_path / "new" / "cache").stat().st_mode & 0o077 == 0


def test_unwritable_cache_falls_back(tmp_path, monkeypatch):
    """Root ignores permission bits, so the PermissionError of a read-only folder is simulated."""
    cache = tmp_path / "readonly"
    cache.mkdir()
    real = tempfile.TemporaryDirectory

    def refuse(*args, dir=None, **kw):
        if dir is not None and Path(dir) == cache:
            raise PermissionError(13, "Permission denied", str(dir))
        return real(*args, dir=dir, **kw)

    monkeypatch.setattr(codegen.tempfile, "TemporaryDirectory", refuse)
    with pytest.warns(RuntimeWarning, match="Permission denied.*temporary folder"):
        out, value = run(cache, monkeypatch)
    assert out.compiled and list(cache.iterdir()) == []
    np.testing.assert_allclose(value, reference(), rtol=1e-14)


def test_no_usable_folder_at_all_runs_on_the_virtual_machine(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setattr(codegen, "_fallback_dir", None)
    monkeypatch.setattr(tempfile, "tempdir", str(blocker / "tmp"))  # the temporary folder fails too
    with pytest.warns(RuntimeWarning, match="virtual machine"):
        out, value = run(blocker / "cache", monkeypatch)
    assert not out.compiled and out.library is None
    np.testing.assert_allclose(value, reference(), rtol=1e-14)


@pytest.mark.parametrize("cc", ["false", "sh -c 'exit 3'"])
def test_compiler_failure_runs_on_the_virtual_machine(cc, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", cc)
    with pytest.warns(RuntimeWarning, match="C compilation failed.*virtual machine"):
        out, value = run(tmp_path / "cache", monkeypatch)
    assert not out.compiled
    assert not list((tmp_path / "cache").glob("*.so"))
    np.testing.assert_allclose(value, reference(), rtol=1e-14)


def test_missing_compiler_runs_on_the_virtual_machine(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-xyz")
    with pytest.warns(RuntimeWarning, match="no C compiler"):
        out, value = run(tmp_path / "cache", monkeypatch)
    assert not out.compiled
    np.testing.assert_allclose(value, reference(), rtol=1e-14)


# --- CLI level (issue 12 rows 4 and 5) --------------------------------------------------------------

TRANSIENT = ["transient", "--f-cut", "200", "--deflection", "0.01", "--ramp-time", "0.01", "--hold-time", "0.01",
             "--set", "n_nodes=100", "--json"]


def cli(cache, monkeypatch, capsys):
    """The transient CLI as a new process meets the cache: nothing built in memory yet."""
    monkeypatch.setenv("CASADI_TYRE_CACHE", str(cache))
    clear_caches()
    code = main(TRANSIENT)
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "Traceback" not in captured.err
    return json.loads(captured.out), captured.err


@pytest.fixture(scope="module")
def clean_cli_run(tmp_path_factory):
    cache = tmp_path_factory.mktemp("cli_clean")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CASADI_TYRE_CACHE", str(cache))
        import io
        from contextlib import redirect_stdout

        buffer = io.StringIO()
        clear_caches()
        with redirect_stdout(buffer):
            assert main(TRANSIENT) == 0
    data = json.loads(buffer.getvalue())
    assert data["integrator"]["compiled"] is True
    return cache, data


@pytest.mark.parametrize("case", ["garbage", "truncated_half"])
def test_cli_transient_with_corrupt_cache_rebuilds(case, clean_cli_run, tmp_path, monkeypatch, capsys):
    clean_cache, clean = clean_cli_run
    cache = tmp_path / "cache"
    cache.mkdir()
    for lib in clean_cache.glob("*.so"):
        data = lib.read_bytes()
        (cache / lib.name).write_bytes(b"garbage" if case == "garbage" else data[: len(data) // 2])
        shutil.copy(codegen.checksum_path(lib), codegen.checksum_path(cache / lib.name))
    data, err = cli(cache, monkeypatch, capsys)
    assert "casadi-tyre: warning:" in err and "removed, rebuilding" in err  # one line on stderr
    assert data["integrator"]["compiled"] is True
    assert data["vertical_load_N"] == pytest.approx(clean["vertical_load_N"], rel=1e-12)
    assert data["history"]["vertical_load_N"] == pytest.approx(clean["history"]["vertical_load_N"], rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("where", ["under_a_file", "is_a_file"])
def test_cli_transient_with_unusable_cache_falls_back(where, clean_cli_run, tmp_path, monkeypatch, capsys):
    _, clean = clean_cli_run
    blocker = tmp_path / "file"
    blocker.write_text("x")
    data, err = cli(blocker / "cache" if where == "under_a_file" else blocker, monkeypatch, capsys)
    assert "casadi-tyre: warning:" in err and "not usable" in err
    assert data["integrator"]["compiled"] is True
    assert data["vertical_load_N"] == pytest.approx(clean["vertical_load_N"], rel=1e-12)


def test_cli_process_with_truncated_library_exits_0_not_sigbus(clean_cli_run, tmp_path):
    """Row 4 as a user meets it: a fresh process whose cache holds half a library (and the checksum of
    the whole one). Loading it used to kill the process with SIGBUS (exit 135)."""
    import os
    import subprocess
    import sys

    clean_cache, clean = clean_cli_run
    cache = tmp_path / "cache"
    cache.mkdir()
    for lib in clean_cache.glob("*.so"):
        data = lib.read_bytes()
        (cache / lib.name).write_bytes(data[: len(data) // 2])
        shutil.copy(codegen.checksum_path(lib), codegen.checksum_path(cache / lib.name))
    env = dict(os.environ, CASADI_TYRE_CACHE=str(cache), PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    done = subprocess.run([sys.executable, "-m", "casadi_tyre", *TRANSIENT], capture_output=True, text=True,
                          env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "removed, rebuilding" in done.stderr and "Traceback" not in done.stderr
    assert json.loads(done.stdout)["vertical_load_N"] == pytest.approx(clean["vertical_load_N"], rel=1e-12)
