"""Command line: ``grainflow run | list | show-config | bench | validate``."""

import argparse
import json
import math
import os
import sys
import traceback
from pathlib import Path

from grainflow import __version__
from grainflow.config import ConfigError


class UsageError(ConfigError):
    """A command-line argument is wrong (exit 2)."""


def _read_case_file(path):
    """Check a case file path before it is parsed: a folder, an unreadable or non-UTF-8
    file gives a one-line ConfigError naming the file."""
    path = Path(path)
    if path.is_dir():
        hint = " (a run folder: give its config.toml)" if (path / "config.toml").exists() \
            else ""
        raise ConfigError(f"case {path} is a folder, not a case file{hint}; give a registered "
                          f"case name (grainflow list case) or a .toml file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"case file {path} cannot be read: {exc.strerror}") from None
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise ConfigError(f"case file {path}: not UTF-8 text (byte 0x{data[exc.start]:02x} "
                          f"on line {line}); save it as UTF-8") from None


def _load(args):
    from grainflow.cases import DEFAULT_CASE, load_case

    if args.case and Path(args.case).exists():
        _read_case_file(args.case)
    config = load_case(args.case or DEFAULT_CASE, args.set or [])
    # particle files: a relative path is found from the working folder or, failing that,
    # from the case file's folder; the resolved config keeps it absolute (reruns elsewhere)
    base = Path(args.case).parent if args.case and Path(args.case).is_file() else None
    for insert in getattr(getattr(config, "particles", None), "insert", []):
        if getattr(insert, "method", "") == "file" and insert.file:
            path = Path(insert.file).expanduser()
            if not path.is_absolute() and not path.exists() and base is not None and \
                    (base / path).exists():
                path = base / path
            insert.file = str(path.resolve()) if path.exists() else insert.file
    return config


def _is_particles_in_fluid(config):
    return getattr(config, "kind", "dem") == "particles-in-fluid"


def _check_stop_time(stop_time):
    if stop_time is not None and not (math.isfinite(stop_time) and stop_time > 0):
        raise UsageError(f"--stop-time {stop_time:g} s: allowed a finite time > 0 s (the "
                         f"simulated time to stop at, with a checkpoint)")


def _run_folder_of(case):
    """The run folder a case file lies in (its config.toml beside a checkpoint or
    versions.json), else None."""
    if not case:
        return None
    path = Path(case)
    if path.name == "config.toml" and path.is_file() and (
            (path.parent / "versions.json").exists() or
            (path.parent / "checkpoint.npz").exists()):
        return path.parent
    return None


def _output_folder(args, config):
    """``--output``, else: a run folder's own config.toml reruns into a new folder beside it
    (``DIR-rerun``, ``DIR-rerun2``, ...; with --restart it continues DIR itself), anything
    else into ``runs/CASE``."""
    if args.output:
        return Path(args.output)
    folder = _run_folder_of(args.case)
    if folder is None:
        return Path("runs") / config.name
    if args.restart:
        return folder
    from grainflow.io.rundir import existing_run_files

    for k in range(1, 1000):
        candidate = folder.with_name(folder.name + "-rerun" + (str(k) if k > 1 else ""))
        if not existing_run_files(candidate) and not (candidate.exists()
                                                      and not candidate.is_dir()):
            return candidate
    raise UsageError(f"{folder}: 999 reruns beside it already; give --output")


def cmd_run_particles_in_fluid(args, config, output, folder):
    """``grainflow run`` of a particles-in-fluid case: its model in the run loop
    (``cases.particles_in_fluid.runner.build_simulation``), with --stop-time, --restart,
    --overwrite, --smoke and --quiet as for the other cases."""
    from grainflow.cases.particles_in_fluid.runner import build_simulation
    from grainflow.simulation.simulation import RunStopped

    if folder is not None and not args.output and not args.quiet:
        print(f"rerunning {args.case}" + ("" if args.restart else f" into {output}"),
              file=sys.stderr, flush=True)
    sim = build_simulation(config, output, restart=args.restart, progress=not args.quiet,
                           overwrite=args.overwrite)
    model = sim.model
    stop_time = args.stop_time
    if args.smoke:
        stop_time = min(stop_time or float("inf"), model.time + 200 * model.dt)
    if stop_time is not None and stop_time <= model.time:
        raise UsageError(f"--stop-time {stop_time:g} s: the run is at t = "
                         f"{model.time:.6g} s already; allowed > {model.time:.6g} s")
    ends = _end_text(config, sim, stop_time, args)
    t_c = sim.info.get("collision_time")
    steps = f"dt = {model.dt:.3g} s" + (f" (collision time t_c = {t_c:.3g} s = "
                                        f"{t_c / model.dt:.3g} dt)" if t_c else "")
    start = f", from t = {model.time:.6g} s (step {model.step_count})" if args.restart else ""
    print(f"grainflow {__version__}: case {config.name} ({model.mode}), {model.count} "
          f"particle{'s' if model.count != 1 else ''}, {steps}, {ends}{start} -> {output}",
          file=sys.stderr, flush=True)
    try:
        summary = sim.run(stop_time=stop_time)
    except RunStopped as exc:
        print(_one_line(exc), file=sys.stderr)
        return exc.exit_code
    print(sim.summary_line(summary))
    return 0


def _end_text(config, sim, stop_time, args):
    """"end time ..." of the first line: the case's, or the --stop-time / --smoke end in
    force with the case's beside it."""
    end = config.time.end_time
    if stop_time is not None and sim._step_at(stop_time) < sim.end_step:
        why = "--smoke: 200 steps" if args.smoke and (args.stop_time is None
                                                      or stop_time < args.stop_time) \
            else "--stop-time"
        return f"end time {stop_time:.6g} s ({why}; the case's time.end_time = {end:g} s)"
    return f"end time {end:g} s"


def _banner(config, sim, output, stop_time, args):
    """The first line of a run: case, particles, the steps and the collision time, the end
    time in force."""
    info, model = sim.info, sim.model
    t_c = info["collision_time"]
    if hasattr(model, "dem"):  # coupled: particle step, fluid step and t_c apart
        dt_p = model.dem.dt
        steps = (f"particle step dt_p = {dt_p:.3g} s (collision time t_c = {t_c:.3g} s = "
                 f"{t_c / dt_p:.3g} dt_p), fluid step dt_f = {model.dt:.3g} s "
                 f"({model.substeps} sub-steps), {info.get('fluid_cells', 0)} fluid cells")
    else:
        steps = (f"dt = {model.dt:.3g} s (collision time t_c = {t_c:.3g} s = "
                 f"{t_c / model.dt:.3g} dt)")
    ends = _end_text(config, sim, stop_time, args)
    start = f", from t = {model.time:.6g} s (step {model.step_count})" if args.restart else ""
    ranks = (f", {info['ranks']} MPI ranks (blocks {info['decomposition']})"
             if info.get("ranks", 1) > 1 else "")
    return (f"grainflow {__version__}: case {config.name}, {info['particles']} particles"
            f"{ranks}, {steps}, {ends}{start} -> {output}")


def _ranks(args, config=None):
    """``(communicator, blocks per axis)`` of the run: every MPI rank when started by
    ``mpiexec -n N`` (N > 1, the ``[mpi]`` extra installed), else ``(None, None)``. The
    blocks: ``--decomposition``, else the case's ``parallel.decomposition``, else automatic.
    Each rank then runs the cores / N threads unless NUMBA_NUM_THREADS says otherwise (on
    cores of its own: ``main`` pinned it, ``parallel.launcher.pin_rank``)."""
    from grainflow.parallel.communicator import world
    from grainflow.parallel.decomposition import DecompositionError, parse_dims

    try:
        comm = world()
    except RuntimeError as exc:
        raise UsageError(str(exc)) from None
    if comm.size == 1:
        if args.decomposition not in (None, "", "auto", "1,1,1"):
            raise UsageError(f"--decomposition {args.decomposition}: one process runs one "
                             f"block; start the run with mpiexec -n N for N blocks")
        return None, None
    table = list(getattr(getattr(config, "parallel", None), "decomposition", []) or [])
    try:
        if args.decomposition in (None, "") and table:
            dims = parse_dims(",".join(str(b) for b in table), comm.size,
                              key="parallel.decomposition =")
        else:
            dims = parse_dims(args.decomposition, comm.size)
    except DecompositionError as exc:
        raise UsageError(str(exc)) from None
    if "NUMBA_NUM_THREADS" not in os.environ:
        import numba

        numba.set_num_threads(max(1, min(numba.config.NUMBA_NUM_THREADS,
                                         (os.cpu_count() or 1) // comm.size)))
    return comm, dims


def cmd_run(args):
    from grainflow.cases import build_simulation
    from grainflow.simulation.simulation import RunStopped

    _check_stop_time(args.stop_time)
    if args.restart and args.overwrite:
        raise UsageError("--restart and --overwrite: give one (continue the run, or replace "
                         "it)")
    folder = _run_folder_of(args.case)
    config = _load(args)
    output = _output_folder(args, config)
    if args.restart and not args.case and (output / "config.toml").is_file():
        # go on with what the run used, the --set values applied on top
        args.case = str(output / "config.toml")
        config = _load(args)
    if _is_particles_in_fluid(config):
        return cmd_run_particles_in_fluid(args, config, output, folder)
    if args.smoke:
        config.output.snapshot_interval = 0.0
    if folder is not None and not args.output and not args.quiet:
        print(f"rerunning {args.case}" + ("" if args.restart else f" into {output}"),
              file=sys.stderr, flush=True)
    comm, dims = _ranks(args, config)
    sim = build_simulation(config, output, restart=args.restart, progress=not args.quiet,
                           overwrite=args.overwrite, comm=comm, decomposition=dims)
    stop_time = args.stop_time
    if args.smoke:
        stop_time = min(stop_time or float("inf"), sim.model.time + 200 * sim.model.dt)
    if stop_time is not None and stop_time <= sim.model.time:
        raise UsageError(f"--stop-time {stop_time:g} s: the run is at t = "
                         f"{sim.model.time:.6g} s already; allowed > {sim.model.time:.6g} s")
    if sim.root:
        print(_banner(config, sim, output, stop_time, args), file=sys.stderr, flush=True)
    try:
        summary = sim.run(stop_time=stop_time)
    except RunStopped as exc:
        if sim.root:
            print(_one_line(exc), file=sys.stderr)
        return exc.exit_code
    if sim.root:
        print(sim.summary_line(summary))
    return 0


def cmd_list(args):
    import grainflow.cases  # noqa: F401  (registers cases)
    import grainflow.physics.contact  # noqa: F401  (registers laws)
    import grainflow.physics.drag  # noqa: F401
    import grainflow.physics.dense_drag  # noqa: F401
    import grainflow.physics.history  # noqa: F401
    import grainflow.validation  # noqa: F401  (registers validations)
    from grainflow.registry import FAMILIES

    names = [args.family] if args.family else sorted(FAMILIES)
    for name in names:
        if name not in FAMILIES:
            print(f"grainflow: unknown family {name!r}; families: "
                  f"{', '.join(sorted(FAMILIES))}", file=sys.stderr)
            return 2
        registry = FAMILIES[name]
        print(f"{name}:")
        for item in registry.names():
            print(f"  {item:<18} {registry.describe(item)}")
    return 0


def cmd_show_config(args):
    from grainflow.config import to_toml

    print(to_toml(_load(args)), end="")
    return 0


def cmd_bench(args):
    from grainflow.bench.dem import (SIZES, format_hard_sphere_comparison,
                                     format_hard_sphere_rounds, format_result, format_rounds,
                                     run_dem_bench, summarize_hard_sphere_rounds,
                                     summarize_rounds)

    if args.repeat < 1:
        raise ConfigError(f"--repeat {args.repeat}: allowed an integer >= 1")
    sizes = list(SIZES) if args.size == "all" else [args.size]
    comm, dims = _ranks(args)
    if comm is not None:
        return _bench_dem_ranks(args, sizes, comm, dims)
    results = []
    if args.model == "hard_sphere":
        for size in sizes:
            steps = args.steps if args.steps else (50 if size == "1M" else 200)
            pairs = []
            for _ in range(args.repeat):  # hard and soft alternate, round by round
                hard = run_dem_bench(size, steps=steps, warmup=args.warmup,
                                     fastmath=args.fastmath, collision_model="hard_sphere",
                                     dt=args.dt, spacing_fraction=1.0)
                soft = run_dem_bench(size, steps=steps * 10, warmup=args.warmup,
                                     tangential_model="A", fastmath=args.fastmath,
                                     integrator=args.integrator, spacing_fraction=1.0)
                print(format_hard_sphere_comparison(hard, soft), flush=True)
                pairs.append((hard, soft))
            if args.repeat > 1:
                hard, soft = summarize_hard_sphere_rounds(pairs)
                print(format_hard_sphere_rounds(hard, soft), flush=True)
            results += [hard, soft]
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=2))
        return 0
    for size in sizes:
        steps = args.steps if args.steps else (500 if size == "1M" else 2000)
        rounds = []
        for _ in range(args.repeat):
            result = run_dem_bench(size, steps=steps, warmup=args.warmup,
                                   tangential_model=args.model, fastmath=args.fastmath,
                                   integrator=args.integrator)
            print(format_result(result), flush=True)
            rounds.append(result)
        if args.repeat > 1:
            result = summarize_rounds(rounds)
            print(format_rounds(result), flush=True)
        results.append(result)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


def _bench_dem_ranks(args, sizes, comm, dims):
    """``mpiexec -n N grainflow bench dem``: the soft-sphere bed decomposed over the ranks;
    rank 0 prints and writes the JSON file."""
    from grainflow.bench.dem import (format_distributed_result, format_rounds,
                                     run_distributed_dem_bench, summarize_rounds)

    if args.model == "hard_sphere":
        raise UsageError(f"--model hard_sphere on {comm.size} ranks: the decomposed DEM runs "
                         f"soft spheres only; run the hard-sphere bench on one process")
    results = []
    for size in sizes:
        steps = args.steps if args.steps else (500 if size == "1M" else 2000)
        rounds = []
        for _ in range(args.repeat):
            result = run_distributed_dem_bench(comm, size, steps=steps, warmup=args.warmup,
                                               tangential_model=args.model,
                                               fastmath=args.fastmath,
                                               integrator=args.integrator, dims=dims)
            if comm.rank == 0:
                print(format_distributed_result(result), flush=True)
            rounds.append(result)
        if args.repeat > 1:
            result = summarize_rounds(rounds)
            if comm.rank == 0:
                print(format_rounds(result), flush=True)
        results.append(result)
    if args.json and comm.rank == 0:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


def _int_list(text, option, sep=","):
    """``"10,100"`` -> ``[10, 100]`` (positive integers), else a one-line ConfigError."""
    try:
        values = [int(v) for v in text.split(sep)]
    except ValueError:
        values = []
    if not values or min(values) < 1:
        raise ConfigError(f"{option} {text!r}: allowed positive integers separated by {sep!r}")
    return values


def cmd_bench_history(args):
    from grainflow.bench.history import format_history_bench, run_history_bench

    if args.repeat < 1:
        raise ConfigError(f"--repeat {args.repeat}: allowed an integer >= 1")
    kwargs = {}
    if args.elapsed:
        kwargs["steps_list"] = _int_list(args.elapsed, "--elapsed")
    results = run_history_bench(particles=args.particles, rounds=args.repeat, **kwargs)
    print(format_history_bench(results), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2, default=str))
    if args.plot:
        import numpy as np

        from grainflow.io.plots import plot_xy

        steps = sorted({r["steps"] for r in results})
        curves = {}
        for model in dict.fromkeys(r["model"] for r in results):
            cost = {r["steps"]: r["ns_per_particle_step"] for r in results
                    if r["model"] == model and not r["skipped"]}
            curves[model] = np.array([cost.get(n, np.nan) for n in steps])
        plot_xy(args.plot, steps, curves, xlabel="elapsed steps n",
                ylabel="ns per particle-step", logx=True, logy=True,
                title=f"history-force cost, {args.particles} particles, one thread")
    return 0


def cmd_bench_poisson(args):
    from grainflow.bench.poisson import format_poisson_bench, run_poisson_bench

    if args.repeat < 1:
        raise ConfigError(f"--repeat {args.repeat}: allowed an integer >= 1")
    kwargs = {}
    if args.shapes:
        kwargs["shapes"] = [tuple(_int_list(shape, "--shapes", "x"))
                            for shape in args.shapes.split(",")]
        if any(len(shape) != 3 for shape in kwargs["shapes"]):
            raise ConfigError(f"--shapes {args.shapes!r}: allowed a comma list of NXxNYxNZ")
    rows = run_poisson_bench(tolerance=args.tolerance, rounds=args.repeat, **kwargs)
    print(format_poisson_bench(rows), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2, default=str))
    return 0


FLUID_BENCH_CASES = ("sediment", "bed", "bed-mgpcg", "bed-2x")


def cmd_bench_fluid(args):
    from grainflow.bench.fluid import run_fluid_bench, format_fluid_bench, write_readme_section
    from grainflow.fluid.projection import INTERPOLATIONS

    threads = [None if t in ("", "default") else int(t) for t in args.threads.split(",")]
    cases = tuple(c.strip() for c in args.cases.split(",") if c.strip())
    interpolations = tuple(c.strip() for c in args.interpolation.split(",") if c.strip())
    unknown = [c for c in cases if c not in FLUID_BENCH_CASES]
    if unknown or not cases:
        raise ConfigError(f"--cases {args.cases!r}: allowed a comma list of "
                          f"{', '.join(FLUID_BENCH_CASES)}")
    bad = [i for i in interpolations if i not in INTERPOLATIONS]
    if bad or not interpolations:
        raise ConfigError(f"--interpolation {args.interpolation!r}: allowed a comma list of "
                          f"{', '.join(INTERPOLATIONS)}")
    if args.repeat < 1:
        raise ConfigError(f"--repeat {args.repeat}: allowed an integer >= 1")
    result = run_fluid_bench(quick=args.quick, steps=args.steps, isolate=not args.in_process,
                             threads=threads, cases=cases, interpolations=interpolations,
                             repeat=args.repeat)
    result["command"] = "grainflow bench fluid" + (" --quick" if args.quick else "") + \
        (f" --steps {args.steps}" if args.steps else "") + \
        (f" --threads {args.threads}" if args.threads != "default" else "") + \
        (f" --cases {args.cases}" if args.cases != ",".join(FLUID_BENCH_CASES) else "") + \
        (f" --interpolation {args.interpolation}" if args.interpolation != "mean" else "") + \
        (f" --repeat {args.repeat}" if args.repeat != 1 else "")
    table = format_fluid_bench(result)
    print(table, flush=True)
    # results go where --output says (default a run folder), never into ./benchmarks
    folder = Path(args.output or Path("runs") / "bench-fluid")
    json_path = args.json or (None if args.quick else folder / "fluid_bench.json")
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(result, indent=2, default=str) + "\n")
    readme = args.readme or (None if args.quick else folder / "README.md")
    if readme:
        Path(readme).parent.mkdir(parents=True, exist_ok=True)
    if readme:
        write_readme_section(readme, result)
    return 0


def cmd_bench_coupled(args):
    from grainflow.bench.coupled import format_coupled_bench, run_coupled_bench

    comm, dims = _ranks(args)  # under mpiexec: the coupled model on the ranks
    result = run_coupled_bench(args.case, steps=args.steps, warmup=args.warmup,
                               overrides=args.set or [], from_run=args.from_run,
                               profile=args.profile, repeats=args.repeat, comm=comm,
                               dims=dims)
    if comm is not None and comm.rank != 0:
        return 0
    print(format_coupled_bench(result), flush=True)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2, default=str) + "\n")
    return 0


def cmd_bench_machine(args):
    from grainflow.bench.machine import format_machine_bench, run_machine_bench

    threads = [int(t) for t in args.threads.split(",")] if args.threads else None
    result = run_machine_bench(threads=threads, repeats=args.repeats, megabytes=args.megabytes)
    print(format_machine_bench(result), flush=True)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2, default=str) + "\n")
    return 0


def cmd_validate(args):
    from grainflow.validation import VALIDATIONS

    names = VALIDATIONS.names() if args.name == "all" else [args.name]
    for name in names:
        try:
            run = VALIDATIONS.get(name, "validate")
        except KeyError as exc:
            raise UsageError(exc.args[0]) from None
        out = Path(args.output or Path("validation") / name)
        metrics = run(out, quick=args.quick)
        print(f"{name}: {json.dumps(metrics.get('summary', {}))} -> {out}")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) that point to ``--help``."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser():
    parser = _Parser(prog="grainflow", description=__doc__)
    parser.add_argument("--version", action="version", version=f"grainflow {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the Python traceback of an unexpected error")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    run = sub.add_parser("run", help="run a case (registered name or case.toml)")
    run.add_argument("case", nargs="?", help="case name or TOML file (default: bubbling-bed)")
    run.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                     help="override a config value (repeatable)")
    run.add_argument("--output", help="run directory (default: runs/CASE)")
    run.add_argument("--stop-time", type=float, help="stop (with a checkpoint) at this time [s]")
    run.add_argument("--smoke", action="store_true", help="200 steps only, to check a case")
    run.add_argument("--restart", action="store_true", help="continue from OUTPUT/checkpoint.npz")
    run.add_argument("--overwrite", action="store_true",
                     help="replace the earlier run in OUTPUT (its run files are removed first)")
    run.add_argument("--quiet", action="store_true", help="no progress lines")
    run.add_argument("--decomposition", metavar="PX,PY,PZ",
                     help="under mpiexec: blocks per axis (product = ranks; default auto)")
    run.set_defaults(func=cmd_run)

    lst = sub.add_parser("list", help="list registered laws, cases, ...")
    lst.add_argument("family", nargs="?")
    lst.set_defaults(func=cmd_list)

    show = sub.add_parser("show-config", help="print the fully resolved TOML of a case")
    show.add_argument("case", nargs="?")
    show.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE")
    show.set_defaults(func=cmd_show_config)

    bench = sub.add_parser("bench", help="performance benchmarks")
    bench_sub = bench.add_subparsers(dest="target", required=True)
    dem = bench_sub.add_parser("dem", help="DEM throughput on the dense FCC bed")
    dem.add_argument("--size", default="100k", choices=["10k", "100k", "1M", "all"])
    dem.add_argument("--steps", type=int, default=0, help="timed steps (default 2000; 1M: 500)")
    dem.add_argument("--warmup", type=int, default=500)
    dem.add_argument("--model", default="A", help="tangential model, or hard_sphere: the "
                     "hard-sphere model against soft-sphere model A on the same bed")
    dem.add_argument("--dt", type=float, help="hard_sphere time step [s] (default 2e-4)")
    dem.add_argument("--integrator", default="euler")
    dem.add_argument("--fastmath", action="store_true", help="LLVM fast-math force kernels")
    dem.add_argument("--repeat", type=int, default=1, metavar="N",
                     help="N rounds, each a fresh bed (hard_sphere: hard and soft "
                          "alternating); median / min / max of particle-steps/s reported")
    dem.add_argument("--json", help="also write the results to this JSON file")
    dem.add_argument("--decomposition", metavar="PX,PY,PZ",
                     help="blocks per axis under mpiexec -n N (product N; default automatic)")
    dem.set_defaults(func=cmd_bench)
    history = bench_sub.add_parser("history", help="history-force models: cost and memory "
                                                   "per particle against elapsed steps")
    history.add_argument("--particles", type=int, default=100_000)
    history.add_argument("--elapsed", metavar="N1,N2,...",
                         help="elapsed step counts n (default 10,100,1000,10000,100000)")
    history.add_argument("--repeat", type=int, default=1, metavar="N",
                         help="N rounds, the models alternating; median / min / max of the "
                              "cost per particle-step reported")
    history.add_argument("--json", help="also write the results to this JSON file")
    history.add_argument("--plot", help="also plot cost against n into this PNG")
    history.set_defaults(func=cmd_bench_history)
    poisson = bench_sub.add_parser("poisson", help="pressure Poisson solver: iterations and "
                                                   "cell-solves per second")
    poisson.add_argument("--tolerance", type=float, default=1e-6)
    poisson.add_argument("--shapes", metavar="NXxNYxNZ,...",
                         help="grids to time (default 32x32x32,64x64x64,120x65x60,40x100x6)")
    poisson.add_argument("--repeat", type=int, default=1, metavar="N",
                         help="N rounds, the methods alternating; median / min / max of "
                              "cell-solves/s reported")
    poisson.add_argument("--json", help="also write the results to this JSON file")
    poisson.set_defaults(func=cmd_bench_poisson)

    fluid = bench_sub.add_parser("fluid", help="flow solver: cell-steps per second on the "
                                               "sediment-channel and fluidized-bed grids")
    fluid.add_argument("--quick", action="store_true", help="small grids, few steps (CI)")
    fluid.add_argument("--steps", type=int, default=None, help="timed steps per case")
    fluid.add_argument("--in-process", action="store_true",
                       help="run the cases in this process (peak RSS is then cumulative)")
    fluid.add_argument("--threads", default="default",
                       help="comma list of thread counts (NUMBA/OpenBLAS/OMP) to run every "
                            "case with, e.g. 'default,1'")
    fluid.add_argument("--cases", default=",".join(FLUID_BENCH_CASES),
                       help="comma list of cases (default all: "
                            + ", ".join(FLUID_BENCH_CASES) + ")")
    fluid.add_argument("--interpolation", default="mean",
                       help="comma list of FlowSolver interpolations to compare, run "
                            "alternately (mean, linear: the scheme before 0.2)")
    fluid.add_argument("--repeat", type=int, default=1,
                       help="rounds of all variants, alternating; median / min / max reported")
    fluid.add_argument("--output", help="folder of the results (default runs/bench-fluid): "
                                        "fluid_bench.json and README.md, none with --quick")
    fluid.add_argument("--json", help="results JSON (default OUTPUT/fluid_bench.json; "
                                      "none with --quick)")
    fluid.add_argument("--readme", help="markdown file to update with the table (default "
                                        "OUTPUT/README.md; none with --quick)")
    fluid.set_defaults(func=cmd_bench_fluid)

    sscp = bench_sub.add_parser("sscp1", help="coupled CFD-DEM: wall time per simulated "
                                              "second of the SSCP-I bed (or --case)")
    sscp.add_argument("--case", default="sscp1", help="a registered coupled case")
    sscp.add_argument("--steps", type=int, default=10, help="timed fluid steps")
    sscp.add_argument("--warmup", type=int, default=3)
    sscp.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE")
    sscp.add_argument("--from-run", metavar="RUN_DIR",
                      help="start from this run directory's config.toml and checkpoint.npz "
                           "(a developed bed) instead of the case's packed start")
    sscp.add_argument("--profile", type=int, default=0, metavar="K",
                      help="also list the K functions (kernels) with the most wall time")
    sscp.add_argument("--repeat", type=int, default=1, metavar="R",
                      help="time the same steps R times from the state after the warm-up "
                           "and report the median, fastest and slowest (the machine's spread)")
    sscp.add_argument("--json", help="also write the results to this JSON file")
    sscp.add_argument("--decomposition", metavar="PX,PY,PZ",
                      help="under mpiexec: fluid blocks per axis (product = ranks; default "
                           "auto); the result adds the messages, bytes and MPI time per rank")
    sscp.set_defaults(func=cmd_bench_coupled)

    machine = bench_sub.add_parser("machine", help="how this machine's cores scale: a "
                                   "compute-bound and a bandwidth-bound kernel at 1..N threads")
    machine.add_argument("--threads", help="comma-separated thread counts (default 1..N)")
    machine.add_argument("--repeats", type=int, default=3)
    machine.add_argument("--megabytes", type=float, default=160.0,
                         help="size of each stream array [MB] (default 160)")
    machine.add_argument("--json", help="also write the results to this JSON file")
    machine.set_defaults(func=cmd_bench_machine)

    val = sub.add_parser("validate", help="run a validation case: figures + metrics.json")
    val.add_argument("name", help="validation name or 'all'")
    val.add_argument("--output", help="output folder (default validation/NAME)")
    val.add_argument("--quick", action="store_true", help="fewer points, for tests")
    val.set_defaults(func=cmd_validate)
    return parser


def _one_line(text):
    """A message on one line (the first line in full, the rest joined with ' | ')."""
    lines = [line.strip() for line in str(text).splitlines() if line.strip()]
    return " | ".join(lines) if lines else ""


def _os_error(exc):
    """Exit 1: the file system refused (a path, its permissions, the free space)."""
    where = f" {exc.filename}" if exc.filename else ""
    print(f"grainflow: cannot write or read{where}: {exc.strerror or _one_line(exc)} (check "
          f"the path, its permissions and the free space)", file=sys.stderr)
    return 1


def main(argv=None):
    """The command line; returns the exit code: 0 done, 2 a bad input (configuration, case
    file, checkpoint, argument), 1 the environment (file system) or an unexpected error, 3
    an unstable run, 130 interrupted. Every error is one line on stderr; ``--debug`` (or
    GRAINFLOW_DEBUG=1) adds the traceback of unexpected ones."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv or os.environ.get("GRAINFLOW_DEBUG", "") not in ("", "0")
    argv = [a for a in argv if a != "--debug"]
    from grainflow.parallel.launcher import launched_size, pin_rank

    ranks = None
    if launched_size() > 1:  # under mpiexec: the ranks end together, or a failed one
        pin_rank()  # on cores of its own, before MPI starts
        from grainflow.parallel.communicator import RankExit  # ends the others

        ranks = RankExit.begin()
    held = []
    code = _main(argv, debug, held)
    if ranks is not None:
        sys.stdout.flush()
        ranks.end(code, held)
    return code


def _main(argv, debug, held):
    """Run the command; an error the other ranks report as well goes to ``held`` instead of
    stderr on ranks > 0 (rank 0 reports it once)."""
    from grainflow.parallel.launcher import launched_rank

    quiet = launched_rank() > 0  # under mpiexec, rank 0 reports what every rank would
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except SystemExit as exc:  # argparse: --help, --version, usage errors
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except KeyboardInterrupt:
        print("grainflow: interrupted (Ctrl-C) before the run started stepping",
              file=sys.stderr)
        return 130
    except ConfigError as exc:
        kind = "configuration error: " if type(exc) is ConfigError else ""
        line = f"grainflow: {kind}{_one_line(exc)}"
        if quiet:
            held.append(line)
        else:
            print(line, file=sys.stderr)
        return 2
    except FileNotFoundError as exc:
        if exc.errno is None:  # grainflow's own "no such input" message
            print(f"grainflow: {_one_line(exc)}", file=sys.stderr)
            return 2
        return _os_error(exc)
    except OSError as exc:
        return _os_error(exc)
    except MemoryError:
        print("grainflow: out of memory (a smaller case, fewer particles or cells)",
              file=sys.stderr)
        return 1
    except Exception as exc:  # last resort: one line, never a traceback unless asked
        if debug:
            traceback.print_exc()
        print(f"grainflow: internal error: {type(exc).__name__}: {_one_line(exc)}"
              + ("" if debug else " (rerun with --debug for the traceback)"), file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
