"""``hyon sweep``: the command line of sweeps."""

from __future__ import annotations

from pathlib import Path

from hyon.outputs import check_output_folder
from hyon.sweep.executors import make_executor
from hyon.sweep.jobs import check_jobs
from hyon.sweep.models import check_models
from hyon.sweep.search import SweepOutcome, expected_runs, run_sweep
from hyon.sweep.spec import Sweep, describe
from hyon.sweep.table import TABLE_FILES
from hyon.sweep.validation import load_sweep, read_task


def default_out_dir(spec_path: Path) -> Path:
    stem = spec_path.name.removesuffix(".yaml").removesuffix(".sweep")
    return Path("out") / "sweeps" / stem


def add_sweep_arguments(parser) -> None:
    parser.add_argument("spec", help="sweep spec, e.g. scenarios/recovery_map.sweep.yaml")
    parser.add_argument("--out", metavar="DIR",
                        help="folder of the results table (default out/sweeps/NAME)")
    parser.add_argument("--jobs", type=int, metavar="N",
                        help="parallel processes (default: the CPUs this process may use; "
                        "at most 4 per CPU)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on this Dask distributed scheduler, e.g. tcp://host:8786")
    parser.add_argument("--fresh", action="store_true",
                        help="recompute every run instead of resuming the table")
    parser.add_argument("--dry-run", action="store_true",
                        help="check the spec and list the runs; simulate nothing")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def prepare(args, extra: tuple[str, ...] = ()) -> tuple[Sweep, Path]:
    """The loaded sweep and its checked output folder (``extra``: more files
    the command writes there)."""
    check_jobs(args.jobs)
    sweep = load_sweep(args.spec)
    out = Path(args.out) if args.out is not None else default_out_dir(sweep.path)
    check_output_folder(args.out if args.out is not None else out, "--out",
                        inputs=sweep_inputs(sweep), files=[*TABLE_FILES, *extra])
    return sweep, out


def sweep_inputs(sweep: Sweep) -> list[Path]:
    """The files every run of the sweep reads: no output may replace them."""
    first = sweep.grid()[0] if not sweep.spec.search else \
        {**sweep.grid()[0], sweep.spec.search.name: sweep.spec.search.lo}
    return [sweep.path, *read_task(sweep.task(first)).inputs]


def run_sweep_for(args, sweep: Sweep, out: Path):
    """Runs the sweep with the executor and options the command line asked for."""
    executor = make_executor(args.jobs, args.scheduler)
    try:
        return run_sweep(sweep, out, executor, progress=not args.quiet, resume=not args.fresh)
    finally:
        executor.close()


def cmd_sweep(args) -> int:
    sweep, out = prepare(args)
    check_models(sweep)
    if args.dry_run:
        print(plan_text(sweep))
        return 0
    print(summary_text(run_sweep_for(args, sweep, out)))
    return 0


def plan_text(sweep: Sweep) -> str:
    points = sweep.grid()
    s = sweep.spec.search
    lines = [f"{sweep.path}: {len(points)} grid point(s) over {sweep.spec.scenario}"
             + (f", each bisecting {s.name} in [{s.lo}, {s.hi}] to {s.tolerance}" if s else "")
             + f"; about {expected_runs(sweep)} run(s)"]
    for point in points[:20]:
        values = {**point, s.name: s.hi} if s else point
        task = sweep.task(values)
        lines.append(f"  {task.key}  {describe(values)}: {task.overrides}")
    if len(points) > 20:
        lines.append(f"  ... and {len(points) - 20} more")
    return "\n".join(lines)


def summary_text(outcome: SweepOutcome) -> str:
    t = outcome.table
    lines = [f"{outcome.ran} run(s) simulated, {outcome.resumed} resumed from the table; "
             f"{outcome.fell} of them fell, {outcome.errors} with errors",
             f"results: {t.csv_path} and {t.json_path}"]
    for row in t.searches:
        values = {k: row[k] for k in t.sweep.axis_names}
        lines.append(f"  {describe(values)}: largest recovered {t.sweep.spec.search.name} "
                     f"{row['largest_recovered']} (fell at {row['smallest_fallen']}, "
                     f"{row['probes']} probes)")
    return "\n".join(lines)


def register(subparsers) -> None:
    """Adds ``hyon sweep`` to the command line."""
    sweep = subparsers.add_parser("sweep", help="run a grid of scenario overrides")
    add_sweep_arguments(sweep)
    sweep.set_defaults(func=cmd_sweep)
