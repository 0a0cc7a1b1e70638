"""Generate C code for CasADi Functions, compile it with the system C compiler, cache and load it.

The cache key is a SHA-256 of the serialised Functions (which holds every constant baked into the
code: parameters, mode shapes, window nodes, road profile), the CasADi version and the compiler
command. The cache folder is ``$CASADI_TYRE_CACHE`` or the user cache folder
(``$XDG_CACHE_HOME/casadi_tyre``, default ``~/.cache/casadi_tyre``).

The cache holds code that this process loads and runs, so **the cache folder must be writable only by
its user** (the default one is). Within that assumption every entry is checked before it is loaded:

* a library ``KEY.so`` is written to a temporary file in the cache folder and renamed into place
  (atomic), then its SHA-256 is written beside it as ``KEY.sha256`` (also temp + rename), so a reader
  sees either no entry, a library without checksum, or a complete pair;
* before ``casadi.external`` the library's bytes are hashed and compared with ``KEY.sha256``; a
  missing or mismatched checksum (a truncated, garbage or half-copied file) removes the entry and
  rebuilds it, with a warning. An unverified file is never loaded (loading a truncated shared library
  can kill the process with SIGBUS);
* a cache folder that cannot be created or written (no permission, a path under a regular file, a
  read-only file system), or one that other users could write (owned by another user, or group- or
  world-writable), falls back to a temporary folder of this process (removed at exit), with a
  warning; a new cache folder is created with permissions 0700;
* without a working compiler, when compilation fails, or when even a verified library does not load,
  the Functions run on CasADi's virtual machine, with a warning. The results are the same, only slower.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

FLAGS = ["-O2", "-shared", "-fPIC"]
#: Suffix of the checksum file written beside each library.
CHECKSUM_SUFFIX = ".sha256"

_fallback_dir: Path | None = None


def cache_dir() -> Path:
    root = os.environ.get("CASADI_TYRE_CACHE")
    if root:
        return Path(root)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "casadi_tyre"


def compiler() -> list[str] | None:
    """The C compiler command: $CC, else cc or gcc on PATH; None if there is none."""
    cc = os.environ.get("CC")
    if cc:
        parts = shlex.split(cc)
        return parts if parts and shutil.which(parts[0]) else None
    for name in ("cc", "gcc", "clang"):
        if shutil.which(name):
            return [name]
    return None


@dataclass
class Compiled:
    """Loaded Functions (by name) and how they were obtained."""

    functions: dict[str, ca.Function]
    compiled: bool
    compile_time_s: float  # 0 when loaded from the cache or not compiled
    cached: bool
    library: str | None


def _warn(message: str) -> None:
    warnings.warn(message, RuntimeWarning, stacklevel=3)


def file_digest(path: Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def checksum_path(library: Path) -> Path:
    return library.with_suffix(CHECKSUM_SUFFIX)


def verify(library: Path) -> str:
    """Why ``library`` must not be loaded ("" if its checksum file matches its bytes)."""
    stored_at = checksum_path(library)
    try:
        stored = stored_at.read_text().split()
    except FileNotFoundError:
        return f"has no checksum file {stored_at.name}"
    except (OSError, UnicodeDecodeError) as exc:
        return f"has an unreadable checksum file ({exc})"
    try:
        actual = file_digest(library)
    except OSError as exc:
        return f"cannot be read ({exc})"
    if not stored or stored[0] != actual:
        return "does not match its checksum (truncated or corrupt)"
    return ""


def _remove(*paths: Path) -> None:
    for path in paths:
        try:
            path.unlink()
        except FileNotFoundError:
            pass
        except OSError as exc:
            _warn(f"could not remove corrupt cache file {path}: {exc}")


def _atomic_write_text(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        _remove(Path(tmp))
        raise


def unsafe(folder: Path) -> str:
    """Why code in ``folder`` must not be loaded because other users could write it ("" if safe or
    absent; not checked where the platform has no user ids)."""
    if not hasattr(os, "geteuid"):  # pragma: no cover - Windows
        return ""
    try:
        st = folder.stat()
    except OSError:
        return ""
    if not folder.is_dir():
        return ""
    if st.st_uid != os.geteuid():
        return f"is owned by another user (uid {st.st_uid})"
    if st.st_mode & 0o022:
        return f"is writable by other users (mode {st.st_mode & 0o777:o}; chmod 700 it)"
    return ""


def _process_temp_dir() -> Path:
    """A private temporary cache folder of this process, removed at exit."""
    global _fallback_dir
    if _fallback_dir is None or not _fallback_dir.is_dir():
        _fallback_dir = Path(tempfile.mkdtemp(prefix="casadi_tyre_cache_"))
        atexit.register(shutil.rmtree, str(_fallback_dir), True)
    return _fallback_dir


class _CompileFailed(Exception):
    """The compiler ran and failed (not a problem of the cache folder)."""


def _build(functions: list[ca.Function], key: str, cc: list[str], folder: Path) -> Path:
    """Generate, compile and install ``folder/KEY.so`` with its checksum; OSError if the folder is
    unusable, _CompileFailed if the compiler fails."""
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    library = folder / f"{key}.so"
    with tempfile.TemporaryDirectory(dir=folder, prefix=".build_") as tmp:
        gen = ca.CodeGenerator(f"{key}.c", {"with_header": False})
        for f in functions:
            gen.add(f)
        try:
            gen.generate(tmp + os.sep)
        except RuntimeError as exc:  # CasADi reports file errors as RuntimeError
            raise OSError(f"cannot write generated code into {tmp}: {exc}") from None
        target = Path(tmp) / f"{key}.so"
        cmd = cc + FLAGS + [str(Path(tmp) / f"{key}.c"), "-o", str(target), "-lm"]
        try:
            done = subprocess.run(cmd, capture_output=True, text=True)
        except OSError as exc:
            raise _CompileFailed(f"cannot run the C compiler ({' '.join(cmd)}): {exc}") from None
        if done.returncode != 0 or not target.is_file():
            raise _CompileFailed(f"C compilation failed ({' '.join(cmd)}): {done.stderr[-400:]}")
        digest = file_digest(target)
        _remove(checksum_path(library))  # never leave an old checksum beside a new library
        os.replace(target, library)  # atomic: concurrent runs never see a half-written library
    _atomic_write_text(checksum_path(library), f"{digest}  {library.name}\n")
    return library


def _load(plain: dict[str, ca.Function], library: Path) -> dict[str, ca.Function] | None:
    try:
        return {n: ca.external(n, str(library)) for n in plain}
    except RuntimeError:
        return None


def compile_functions(name: str, functions: list[ca.Function], enabled: bool = True) -> Compiled:
    """C code for ``functions`` in one shared library, compiled once and cached (checked before each
    load, see the module docstring); loaded with ``casadi.external``. ``enabled=False`` (or no
    compiler, or any failure) returns the Functions unchanged, with a warning unless disabled."""
    plain = {f.name(): f for f in functions}
    vm = Compiled(plain, False, 0.0, False, None)
    if not enabled:
        return vm
    cc = compiler()
    if cc is None:
        _warn("no C compiler found (set CC): running on CasADi's virtual machine, which is slower")
        return vm
    digest = hashlib.sha256()
    digest.update(ca.__version__.encode())
    digest.update(" ".join(cc + FLAGS).encode())
    for f in functions:
        digest.update(f.serialize().encode())
    key = f"{name}_{digest.hexdigest()[:20]}"
    start = time.perf_counter()
    folders = [cache_dir()]
    while folders:
        folder = folders.pop(0)
        why = unsafe(folder)
        if why:
            fallback = _process_temp_dir_or_none()
            if fallback is None or fallback == folder:
                _warn(f"compiled-code cache folder {folder} {why}; running on CasADi's virtual machine")
                return vm
            _warn(f"compiled-code cache folder {folder} {why}: its code is not loaded; using the temporary "
                  f"folder {fallback} for this process")
            folders.append(fallback)
            continue
        library = folder / f"{key}.so"
        try:
            present = library.is_file()
        except OSError:
            present = False
        if present:
            problem = verify(library)
            if not problem:
                loaded = _load(plain, library)
                if loaded is not None:
                    return Compiled(loaded, True, 0.0, True, str(library))
                problem = "does not load"
            _warn(f"compiled-code cache entry {library} {problem}: removed, rebuilding it")
            _remove(library, checksum_path(library))
        try:
            library = _build(functions, key, cc, folder)
        except _CompileFailed as exc:
            _warn(f"{exc}; running on CasADi's virtual machine")
            return vm
        except OSError as exc:
            if folder == cache_dir():
                fallback = _process_temp_dir_or_none()
                if fallback is not None:
                    _warn(f"compiled-code cache folder {folder} is not usable ({exc}); using the temporary "
                          f"folder {fallback} for this process (set CASADI_TYRE_CACHE to a writable folder)")
                    folders.append(fallback)
                    continue
            _warn(f"cannot write compiled code ({exc}); running on CasADi's virtual machine")
            return vm
        if verify(library):  # re-check what we just wrote (a full disk truncates silently)
            _remove(library, checksum_path(library))
            _warn(f"compiled library {library} failed its check after writing; running on CasADi's virtual machine")
            return vm
        loaded = _load(plain, library)
        if loaded is None:
            _remove(library, checksum_path(library))
            _warn(f"compiled library {library} does not load; running on CasADi's virtual machine")
            return vm
        return Compiled(loaded, True, time.perf_counter() - start, False, str(library))
    return vm  # pragma: no cover - the loop always returns


def _process_temp_dir_or_none() -> Path | None:
    try:
        return _process_temp_dir()
    except OSError:
        return None
