"""Run the studies: ``python -m studies [NAME ...]`` (all by default), in parallel over the cores.

Each study runs in its own process (``python studies/figNN_*.py``); its checks and output files are
reported as it finishes. The exit status is 1 if a trend of MODEL.md section 8 was not reproduced.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

HERE = Path(__file__).parent
NAMES = sorted(p.stem for p in [*HERE.glob("fig*.py"), *HERE.glob("rolling_*.py")])


def run(name: str) -> tuple[str, int, float, str]:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, str(HERE / f"{name}.py")], capture_output=True, text=True)
    text = done.stdout + "".join(line + "\n" for line in done.stderr.splitlines()
                                 if "Event support is experimental" not in line)
    return name, done.returncode, time.perf_counter() - start, text


def main(argv: list[str]) -> int:
    names = [n for n in NAMES if not argv or any(a in n for a in argv)]
    if not names:
        print(f"no study matches {argv}; studies: {', '.join(NAMES)}", file=sys.stderr)
        return 2
    workers = os.cpu_count() or 1
    print(f"running {len(names)} studies, {workers} at a time; output in {HERE / 'output'}", flush=True)
    failed = 0
    with ThreadPoolExecutor(workers) as pool:
        jobs = [pool.submit(run, n) for n in names]
        for k, job in enumerate(as_completed(jobs), 1):
            name, code, seconds, text = job.result()
            failed += code != 0
            print(f"[{k}/{len(names)}] {'ok' if code == 0 else 'FAILED'}: {name} ({seconds:.0f} s)\n{text}", flush=True)
    print("all trends reproduced" if not failed else f"{failed} studies did not reproduce their trends")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
