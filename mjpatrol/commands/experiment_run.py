"""``mjpatrol experiment run SPEC``: run a declarative sweep, resumably (docs/experiments.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "run a spec's parameter sweep (local process pool or Ray); resumes where it stopped"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", help="experiment spec, .toml or .yaml (see experiments/)")
    parser.add_argument("--workers", type=int, default=None,
                        help="parallel workers (default: CPU count, or the Ray cluster's CPUs)")
    parser.add_argument("--backend", choices=("local", "ray"), default="local",
                        help="local: spawned process pool (default); ray: Ray actors")
    parser.add_argument("--ray-address", default=None, metavar="ADDR",
                        help="join a running Ray cluster, e.g. HOST:6379 (default: start "
                             "a local Ray)")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="results directory (default: results/<spec name>)")
    parser.add_argument("--retry-failed", action="store_true",
                        help="run again the runs whose stored status is failed or timeout")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--report", action="store_true",
                        help="also write the report (summary.md, figures) when done")


def run(args: argparse.Namespace) -> int:
    from mjpatrol.errors import UserError
    from mjpatrol.runner import load_spec, run_sweep

    spec = load_spec(args.spec)  # validated completely before anything runs
    if args.workers is not None and args.workers < 1:
        raise UserError("--workers must be at least 1", "e.g. --workers 2")
    if args.backend == "ray":
        from mjpatrol.runner.backends import import_ray

        import_ray()
    out = args.out or Path("results") / spec.name
    res = run_sweep(spec, out, backend=args.backend, workers=args.workers,
                    ray_address=args.ray_address, retry_failed=args.retry_failed,
                    progress=not args.no_progress)
    print(f"{spec.name}: {res.total} runs, {res.skipped} already stored, {res.ran} run now "
          f"({res.failed} failed) in {res.elapsed_s:.1f} s -> {out / 'results.jsonl'}")
    if args.report:
        from mjpatrol.runner.report import write_report

        print(f"report: {write_report(out)}")
    if res.failed:
        print(f"{res.failed} runs failed; their errors are in the store; rerun them with "
              "--retry-failed")
    return 1 if res.failed else 0
