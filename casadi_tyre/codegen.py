"""Generate C code for CasADi Functions, compile it with the system C compiler, cache and load it.

The cache key is a SHA-256 of the serialised Functions (which holds every constant baked into the
code: parameters, mode shapes, window nodes, road profile), the CasADi version and the compiler
command. The cache folder is ``$CASADI_TYRE_CACHE`` or the user cache folder
(``$XDG_CACHE_HOME/casadi_tyre``, default ``~/.cache/casadi_tyre``). Without a working compiler the
Functions run on CasADi's virtual machine, with a warning.
"""

from __future__ import annotations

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
        return parts if shutil.which(parts[0]) else None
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


def compile_functions(name: str, functions: list[ca.Function], enabled: bool = True) -> Compiled:
    """C code for ``functions`` in one shared library, compiled once and cached; loaded with
    ``casadi.external``. ``enabled=False`` (or no compiler) returns the Functions unchanged."""
    plain = {f.name(): f for f in functions}
    if not enabled:
        return Compiled(plain, False, 0.0, False, None)
    cc = compiler()
    if cc is None:
        warnings.warn("no C compiler found (set CC): running on CasADi's virtual machine, which is slower",
                      RuntimeWarning, stacklevel=2)
        return Compiled(plain, False, 0.0, False, None)
    digest = hashlib.sha256()
    digest.update(ca.__version__.encode())
    digest.update(" ".join(cc + FLAGS).encode())
    for f in functions:
        digest.update(f.serialize().encode())
    key = f"{name}_{digest.hexdigest()[:20]}"
    folder = cache_dir()
    library = folder / f"{key}.so"
    start = time.perf_counter()
    cached = library.exists()
    if not cached:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=folder) as tmp:
            gen = ca.CodeGenerator(f"{key}.c", {"with_header": False})
            for f in functions:
                gen.add(f)
            gen.generate(tmp + os.sep)
            target = Path(tmp) / f"{key}.so"
            cmd = cc + FLAGS + [str(Path(tmp) / f"{key}.c"), "-o", str(target), "-lm"]
            done = subprocess.run(cmd, capture_output=True, text=True)
            if done.returncode != 0:
                warnings.warn(f"C compilation failed ({' '.join(cmd)}): {done.stderr[-400:]}; "
                              "running on CasADi's virtual machine", RuntimeWarning, stacklevel=2)
                return Compiled(plain, False, 0.0, False, None)
            os.replace(target, library)  # atomic: concurrent runs never load a half-written file
    compile_time = 0.0 if cached else time.perf_counter() - start
    loaded = {n: ca.external(n, str(library)) for n in plain}
    return Compiled(loaded, True, compile_time, cached, str(library))
