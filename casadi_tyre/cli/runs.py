"""Commands on many runs: ``sweep`` (dask.distributed, netCDF) and ``bench`` (benchmark report)."""

from __future__ import annotations

import argparse
import signal
import sys
from typing import Any

from .common import PROG, emit, show_progress, write_all


def cmd_sweep(args: argparse.Namespace) -> None:
    from ..sweeps import check_out, load_spec, sweep

    spec = load_spec(args.spec)  # the whole spec is checked before any case runs
    out = check_out(args.out)
    summary: dict[str, Any] = {}
    try:  # SIGTERM stops like Ctrl-C: the cluster shuts down, finished parts stay
        sweep(spec, out, scheduler=args.scheduler, workers=args.workers, resume=args.resume,
              progress=show_progress(args), summary=summary, _signals=(signal.SIGTERM,))
    except KeyboardInterrupt:
        from ..sweeps.engine import parts_dir

        print(f"{PROG}: sweep stopped; finished cases are kept in {parts_dir(out)} "
              f"(run again with --resume to continue)", file=sys.stderr)
        raise
    dims = " x ".join(f"{d.name} {len(d)}" for d in spec.dims) or "one case"
    lines = [f"Sweep {spec.source}: {spec.analysis}, {summary['cases']} cases ({dims}), base {spec.base}",
             f"  solved {summary['solved']}, failed or rejected {summary['failed']}"
             + (f", {summary['skipped']} already stored (resumed)" if summary["skipped"] else ""),
             f"  {summary['wall_s']:.2f} s on {summary['engine'] or 'nothing to run'}: "
             f"{summary['cases_per_s']:.2f} cases/s",
             f"  results written to {out}"]
    if summary["statuses"]:
        lines.insert(2, "  statuses: " + ", ".join(f"{k} {v}" for k, v in sorted(summary["statuses"].items())))
    emit(args, summary, "\n".join(lines))


def cmd_bench(args: argparse.Namespace) -> None:
    from .. import bench

    data = bench.load(args.json_file)
    text = bench.report(data)
    lines, jobs = [text], []
    if args.markdown:
        jobs.append((args.markdown, lambda tmp: tmp.write_text(text)))
        lines.append(f"markdown written to {args.markdown}")
    if args.plot:
        jobs.append((args.plot, lambda tmp: bench.plot(data, tmp)))
        lines.append(f"plot written to {args.plot}")
    write_all(jobs)
    print("\n".join(lines))


def register(sub, helps: dict[str, str]) -> None:
    """Add this module's commands to the subparsers ``sub``."""
    p = sub.add_parser("sweep", help="parameter sweep on dask.distributed into a netCDF dataset (resumable)",
                       description="Run the cases of a sweep spec (TOML: base set, analysis, [fixed], [sweep] "
                                   "dimensions as lists, {start, stop, num} ranges or a [sweep.lhs] Latin "
                                   "hypercube) and write one xarray dataset as netCDF.")
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep spec (see README, section Sweeps)")
    p.add_argument("--out", required=True, metavar="RESULTS.nc", help="netCDF file to write; finished cases "
                   "stream to RESULTS.nc.parts/ until the end")
    engine = p.add_mutually_exclusive_group()
    engine.add_argument("--scheduler", metavar="ADDRESS", help="a running dask scheduler, tcp://HOST:PORT")
    engine.add_argument("--workers", type=int, default=None, metavar="N",
                        help="workers of the embedded dask LocalCluster, integers >= 1 (default: one per core); "
                             "0 solves in this process without dask")
    p.add_argument("--resume", action="store_true", help="continue a stopped sweep: skip the cases already stored")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object (no progress)")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("bench", help="report of a benchmark run (markdown table, ratios, scaling plot)",
                       description="Turn the pytest-benchmark JSON of benchmarks/test_suite.py into a report.")
    p.add_argument("json_file", metavar="JSON", help="output of pytest benchmarks/ --benchmark-json=JSON")
    p.add_argument("--markdown", metavar="FILE", help="also write the report to FILE")
    p.add_argument("--plot", metavar="FILE", help="plot cost against n_nodes (format by suffix, default .png)")
    p.set_defaults(func=cmd_bench)
