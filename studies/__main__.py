"""Run the studies: ``python -m studies [NAME ...]`` (all by default), in parallel over the cores."""

from __future__ import annotations

import importlib
import multiprocessing
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))

NAMES = sorted(p.stem for p in HERE.glob("fig*.py"))


def run(name: str):
    sys.path.insert(0, str(HERE))
    start = time.perf_counter()
    try:
        checks = importlib.import_module(name).main()
        return name, True, time.perf_counter() - start, f"{len(checks)} checks passed"
    except Exception as exc:  # report every study, then fail at the end
        return name, False, time.perf_counter() - start, f"{type(exc).__name__}: {exc}"


def main(argv: list[str]) -> int:
    names = [n for n in NAMES if not argv or any(a in n for a in argv)]
    if not names:
        print(f"no study matches {argv}; studies: {', '.join(NAMES)}", file=sys.stderr)
        return 2
    print(f"running {len(names)} studies on {os.cpu_count()} cores; output in {HERE / 'output'}")
    failed = 0
    with multiprocessing.get_context("spawn").Pool(min(len(names), os.cpu_count() or 1)) as pool:
        for k, (name, ok, seconds, text) in enumerate(pool.imap_unordered(run, names), 1):
            failed += not ok
            print(f"[{k}/{len(names)}] {'ok  ' if ok else 'FAIL'} {name} ({seconds:.1f} s): {text}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
