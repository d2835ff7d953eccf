"""The ``cranesim`` command line.

Every mistake in what the user gave (a file, a name, a type, a value) ends with one clear
line on stderr and exit code 2; a run that fails after starting exits 1 with its
results on disk and the reason in ``summary.json``.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from orchestrator.cli.progress import Progress, report_run
from orchestrator.errors import CranesimError, InputError
from orchestrator.slaves.process import end_process


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse exits 2 already; keep its one-line form
        self.print_usage(sys.stderr)
        self.exit(2, f"cranesim: error: {message}\n")


def _parse_assignment(text: str) -> tuple[str, Any]:
    if "=" not in text:
        raise InputError(f"--set {text!r} is not instance.variable=value", place="command line",
                         expected="--set crane.load.mass=20000")
    key, _, raw = text.partition("=")
    key = key.strip()
    raw = raw.strip()
    value: Any
    if raw.lower() in ("true", "false"):
        value = raw.lower() == "true"
    else:
        try:
            value = int(raw)
        except ValueError:
            try:
                value = float(raw)
            except ValueError:
                value = raw
    return key, value


def _finite_seconds(text: str) -> float:
    """argparse type: a finite number of seconds (nan, inf and 1e400 are refused here)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid float value: {text[:40]!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text[:40]!r} is not a finite number of seconds")
    return value


def _positive_seconds(text: str) -> float:
    """argparse type: a finite number of seconds > 0."""
    value = _finite_seconds(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"{text[:40]!r} is not a number of seconds > 0")
    return value


def _check_profile_path(path: str) -> None:
    """Before the run, not after it: the profile's file must be one that can be written."""
    target = Path(path)
    if target.is_dir():
        raise InputError("--profile names a folder", file=path, place="--profile", expected="a file path")
    if not target.parent.is_dir():
        raise InputError("--profile: its folder does not exist", file=path, place="--profile",
                         expected="a file in an existing folder")
    try:
        with open(target, "ab"):
            pass
    except OSError as exc:
        raise InputError(f"--profile cannot be written: {exc.strerror}", file=path, place="--profile",
                         expected="a file you can write") from None


def _default_out_dir(name: str) -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("results") / f"{name}-{stamp}"


def cmd_run(args: argparse.Namespace) -> int:
    target = Path(args.target)
    overrides = dict(_parse_assignment(s) for s in args.set or [])
    if args.dump_generated is not None:
        from orchestrator.engine.codegen import prepare_dump_folder

        prepare_dump_folder(args.dump_generated)
    if target.suffix.lower() in (".yaml", ".yml"):
        if getattr(args, "scenario", None):
            raise InputError("--scenario adds a libcosim scenario to a system file; a scenario YAML has its own "
                             "events", file=str(args.scenario), expected="cranesim run SYSTEM --scenario FILE.json")
        from orchestrator.cli.scenario_run import run_scenario_file

        return run_scenario_file(target, args, overrides)
    if target.suffix.lower() not in (".ssd", ".ssp", ".xml") and not target.is_dir():
        raise InputError("is not a system or scenario file", file=str(target),
                         expected="a .ssd, .ssp or scenario .yaml file")
    from orchestrator.scenario import outdir
    from orchestrator.scenario.simulation import Simulation

    if args.out:
        outdir.check_out_dir(args.out, make=False)
    sim = Simulation.from_ssd(target, overrides, base_step=args.base_step, algorithm=args.algorithm,
                              extrapolate=args.extrapolate, isolate=args.isolate, direct=args.direct,
                              step_timeout=args.step_timeout, parameter_set=args.parameter_set,
                              codegen=not args.no_codegen, dump_generated=args.dump_generated)
    if not args.quiet:
        for warning in sim.system.warnings:
            print(f"cranesim: warning: {warning}", file=sys.stderr)
    stop = args.stop_time if args.stop_time is not None else sim.system.structure.stop_time
    scenario_manipulators, scenario_summary = _libcosim_scenario(args, sim)
    if stop is None:
        stop = scenario_summary.get("end")
    if stop is None:
        raise InputError("the system has no DefaultExperiment stopTime", file=str(target),
                         expected="--stop-time SECONDS")
    out_dir = Path(args.out) if args.out else _default_out_dir(target.stem)
    progress = Progress(stop) if (sys.stderr.isatty() and not args.quiet) else None
    from orchestrator.cli.realtime_args import realtime_from_args

    realtime = realtime_from_args(args)
    outdir.claim(out_dir)  # held to the process's end: the summary and replay below are this run's too
    result = sim.run(stop_time=stop, start_time=args.start_time, out_dir=out_dir, outputs=args.output or None,
                     output_interval=args.output_interval, keep_in_memory=False, progress=progress,
                     observers=list(realtime.observers) if realtime else (),
                     manipulators=scenario_manipulators + (list(realtime.manipulators) if realtime else []),
                     extra_summary=scenario_summary.get("summary"))
    if realtime is not None:
        from orchestrator.scenario.simulation import write_summary_or_report

        result.summary.update(realtime.summary())
        write_summary_or_report(out_dir, result.summary)
    from orchestrator.scenario.scenario import write_replay_if_possible

    write_replay_if_possible(out_dir)
    return report_run(result)


def _libcosim_scenario(args: argparse.Namespace, sim) -> tuple[list, dict[str, Any]]:
    """``--scenario file.json``: libcosim's scenario events as manipulators (and its end time)."""
    if not getattr(args, "scenario", None):
        return [], {}
    from orchestrator.manipulators.events import EventLog, EventManipulator
    from orchestrator.scenario.libcosim_scenario import load_libcosim_scenario

    events, end = load_libcosim_scenario(args.scenario, sim.system)
    log = EventLog()
    summary = {"scenario": str(args.scenario), "events": log.fired}
    return [EventManipulator(events, [], log)], {"end": end, "summary": summary}


def cmd_build(args: argparse.Namespace) -> int:
    from orchestrator.crane.build import build_all, ensure_fmu

    built = {name: ensure_fmu(name) for name in args.units} if args.units else build_all()
    for name, path in built.items():
        print(f"{name}: {path}")
    return 0


def cmd_inspect(args: argparse.Namespace) -> int:
    target = Path(args.target)
    if target.suffix.lower() == ".fmu" or (not target.exists() and not target.suffix):
        from orchestrator.model.system import describe_fmu, variables_of

        fmu = _fmu_path(target)
        md, _ = describe_fmu(fmu)
        print(f"{md.modelName} (FMI {md.fmiVersion} co-simulation, {md.generationTool})")
        if md.description:
            print(f"  {md.description}")
        for v in variables_of(md).values():
            print(describe_variable(v))
        return 0
    from orchestrator.crane.resolver import load_system

    system = load_system(target)
    print(f"system {system.structure.system_name}: base step {system.base_step} s, "
          f"{len(system.units)} units, {len(system.connections)} connections")
    for unit in system.units.values():
        print(f"  {unit.name:<12} {unit.model_name:<18} step {unit.step_size} s  {unit.fmu_path}")
        for k, v in unit.start_values.items():
            print(f"      {k} = {v}")
    for c in system.connections:
        extra = f"  (x{c.factor:g} {c.offset:+g})" if (c.factor != 1.0 or c.offset != 0.0) else ""
        print(f"  {c.source}.{c.source_variable} -> {c.target}.{c.target_variable}{extra}")
    return 0


def describe_variable(v: Any) -> str:
    """One variable for ``cranesim inspect``: causality, type, name, unit, start, limits, then its
    description and, for an enumeration, its values (``1 = regular``)."""
    limits = ""
    if v.minimum is not None or v.maximum is not None:
        limits = f"  range [{'' if v.minimum is None else f'{v.minimum:g}'}, " \
                 f"{'' if v.maximum is None else f'{v.maximum:g}'}]"
    text = f"  {v.causality:<12} {v.type_name:<8} {v.name:<28} [{v.unit or '-'}] start={v.start}{limits}"
    if v.description:
        text += f"\n      {v.description}"
    for value, name, description in v.enumeration:
        text += f"\n        {value} = {name}" + (f" ({description})" if description else "")
    return text


def _fmu_path(target: Path) -> Path:
    if target.suffix.lower() == ".fmu":
        if not target.is_file():
            from orchestrator.crane.catalog import project_units

            if target.stem in project_units() and not target.parent.parts:
                from orchestrator.crane.build import ensure_fmu

                return ensure_fmu(target.stem)
            raise InputError("FMU file not found", file=str(target))
        return target
    from orchestrator.crane.build import ensure_fmu

    return ensure_fmu(str(target))


def cmd_validate(args: argparse.Namespace) -> int:
    target = Path(args.target)
    if target.suffix.lower() == ".fmu" or (not target.exists() and not target.suffix):
        from orchestrator.model.system import describe_fmu
        from orchestrator.verify.compliance import check_fmu

        fmu = _fmu_path(target)
        describe_fmu(fmu)  # every check that loading applies (archive, description), before fmpy's own
        problems = check_fmu(fmu) if args.full else _validate_only(fmu)
        for p in problems:
            print(f"{fmu}: {p}", file=sys.stderr)
        if problems:
            return 2
        print(f"{fmu}: valid")
        return 0
    if target.suffix.lower() in (".yaml", ".yml"):
        from orchestrator.scenario.scenario import Scenario

        system = Scenario.load(target).simulation().system  # the checks of a run, against its system
        print(f"{target}: valid (system {system.file}: {len(system.units)} units)")
        return 0
    from orchestrator.crane.resolver import load_system

    system = load_system(target)
    print(f"{system.file}: valid ({len(system.units)} units, {len(system.connections)} connections)")
    return 0


def _validate_only(fmu: Path) -> list[str]:
    from fmpy.validation import validate_fmu

    return validate_fmu(str(fmu))


def cmd_bondgraph(args: argparse.Namespace) -> int:
    from units.catalog import DRAWINGS, GRAPHS

    graphs = {**GRAPHS, **DRAWINGS}
    if args.unit not in graphs:
        raise InputError(f"no bond graph named {args.unit!r}", place="command line",
                         expected="one of " + ", ".join(sorted(graphs)))
    if getattr(args, "c", False):
        from units.bondgraph.ccode import c_source
        from units.bondgraph.errors import BondGraphError

        try:
            print(c_source(graphs[args.unit]().compile()), end="")
        except BondGraphError as exc:
            raise InputError(f"bond graph {args.unit!r} has no C kernel: {exc}", place="command line") from None
        return 0
    print(graphs[args.unit]().to_dot())
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from orchestrator.crane.export import export_all

    out = Path(args.out)
    if args.system_fmu is not None:
        from orchestrator.crane.system_fmu import export_system_fmu

        print(f"system fmu  {export_system_fmu(args.system_fmu, out, args.expose)}")
        return 0
    if args.expose:
        raise InputError("--expose applies to a system FMU only", place="command line",
                         expected="--system-fmu SYSTEM with --expose instance.variable")
    if args.native:
        from orchestrator.crane.native_export import export_native

        native = export_native(out)
        for name, fmu in native["fmus"].items():
            print(f"native  {name}: {fmu}")
        print(f"system  hydraulic (native hydraulics): {native['ssp']}")
        return 0
    result = export_all(out)
    from orchestrator.crane.export import SYSTEMS_DIR
    from orchestrator.scenario.libcosim_scenario import export_scenarios

    export_scenarios(out, SYSTEMS_DIR.parent)
    for name, fmu in result["fmus"].items():
        print(f"fmu     {name}: {fmu}")
    for name, files in result["systems"].items():
        print(f"system  {name}: {files['ssp']}  {files['osp']}")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from orchestrator.observers.recording import read_csv
    from orchestrator.reports.plots import make_plots

    folder = Path(args.folder)
    csv = folder / "results.csv"
    if not csv.is_file():
        raise InputError("no results.csv in this folder", file=str(folder), expected="a run's results folder")
    try:
        arrays = read_csv(csv)
    except ValueError as exc:
        raise InputError(f"results.csv cannot be read: {exc}", file=str(csv)) from None
    for path in make_plots(arrays, folder, folder.name):
        print(path)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(prog="cranesim", description="Offshore crane operations as FMI co-simulation")
    from orchestrator import __version__

    parser.add_argument("--version", action="version", version=f"cranesim {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_ArgumentParser)

    run = sub.add_parser("run", help="run a system (.ssd/.ssp) or a scenario (.yaml)")
    run.add_argument("target", metavar="SYSTEM_OR_SCENARIO",
                     help="a SystemStructure.ssd, an .ssp package, an OspSystemStructure.xml or a scenario .yaml")
    run.add_argument("--out", metavar="DIR", help="results folder (default: results/<name>-<date>-<time>/)")
    run.add_argument("--start-time", type=_finite_seconds, metavar="SECONDS",
                     help="simulated start time in s (default: the system's DefaultExperiment startTime, "
                          "usually 0)")
    run.add_argument("--stop-time", type=_finite_seconds, metavar="SECONDS",
                     help="simulated stop time in s (default: the scenario's stop_time, else the system's "
                          "DefaultExperiment stopTime)")
    run.add_argument("--base-step", type=_positive_seconds, metavar="SECONDS",
                     help="master base step in s (default: the system's osp:FixedStepAlgorithm baseStepSize, "
                          "else its smallest step size hint)")
    run.add_argument("--set", action="append", metavar="INSTANCE.VAR=VALUE",
                     help="set a parameter or input start value in the variable's SI unit, e.g. "
                          "crane.load.mass=20000 (repeatable; default: the system's and scenario's values)")
    run.add_argument("--parameter-set", metavar="NAME",
                     help="read several ParameterBindings as libcosim does: only the sets named NAME "
                          "('' : each component's first; default: SSP 1.0, all apply, later ones win)")
    run.add_argument("--algorithm", choices=["jacobi", "gauss-seidel", "ecco"], default=None,
                     help="master algorithm of a system run (default: the one the system file asks for, "
                          "else jacobi; a scenario has its algorithm:)")
    run.add_argument("--extrapolate", action="store_true",
                     help="linear extrapolation of held inputs (jacobi only; default: off, inputs held)")
    run.add_argument("--output", action="append", metavar="PATTERN",
                     help="glob of instance.variable to record, e.g. 'crane.load.*' (repeatable; default: "
                          "every output)")
    run.add_argument("--scenario", metavar="FILE.json",
                     help="a libcosim scenario file (time events) for a system (default: none)")
    run.add_argument("--output-interval", type=_positive_seconds, metavar="SECONDS",
                     help="recording interval in s, a multiple of the base step (default: every base step)")
    run.add_argument("--quiet", action="store_true", help="no progress bar (default: shown on a terminal)")
    run.add_argument("--isolate", action="store_true",
                     help="run each FMU in its own process (a crashing unit cannot take the master down; "
                          "default: all in this process)")
    run.add_argument("--direct", action="store_true",
                     help="fast path: step PythonFMU units as Python objects, without FMI marshalling "
                          "(default: through FMI)")
    run.add_argument("--no-codegen", action="store_true",
                     help="run the engine's plain interpreted path instead of its generated code (the same "
                          "results, slower; default: generated)")
    run.add_argument("--dump-generated", metavar="DIR",
                     help="write every function the engine generates to DIR as a .py file (default: none)")
    run.add_argument("--profile", metavar="FILE",
                     help="write a cProfile profile of the run (pstats format; default: none)")
    run.add_argument("--step-timeout", type=_positive_seconds, metavar="S",
                     help="--isolate: seconds a unit may take for one step before its process is killed "
                          "and the run fails (default: 60)")
    from orchestrator.cli.realtime_args import add_realtime_arguments

    add_realtime_arguments(run)
    run.set_defaults(func=cmd_run)

    build = sub.add_parser("build", help="build the units' FMUs into the cache")
    build.add_argument("units", nargs="*", metavar="UNIT", help="unit names, e.g. CraneMultibody (default: all)")
    build.set_defaults(func=cmd_build)

    inspect = sub.add_parser("inspect", help="variables of an FMU, or the units and connections of a system")
    inspect.add_argument("target", metavar="FMU_OR_SYSTEM",
                         help="an .fmu file, a project unit by name (e.g. ShipMotion), or a system file")
    inspect.set_defaults(func=cmd_inspect)

    validate = sub.add_parser("validate", help="check an FMU or a system file")
    validate.add_argument("target", metavar="FMU_OR_SYSTEM",
                          help="an .fmu file, a project unit by name, or a system file")
    validate.add_argument("--full", action="store_true",
                          help="FMU: also run it in fmpy and libcosim (default: the model description only)")
    validate.set_defaults(func=cmd_validate)

    export = sub.add_parser("export", help="package the FMUs and shipped systems for other tools (.ssp, OSP)")
    export.add_argument("--out", default="export", metavar="DIR",
                        help="folder for the FMUs, .ssp packages and OSP configurations (default: export/)")
    export.add_argument("--system-fmu", metavar="SYSTEM", default=None,
                        help="instead: one co-simulation FMU of a whole system (ideal, hydraulic, or an .ssd/.ssp "
                             "path), with the operator's inputs and the crane's outputs on its interface "
                             "(default: the unit FMUs and systems)")
    export.add_argument("--expose", action="append", default=[], metavar="INSTANCE.VARIABLE",
                        help="with --system-fmu: show this inner variable too (repeatable; default: none)")
    export.add_argument("--native", action="store_true",
                        help="instead: CraneHydraulics.fmu and WinchHydraulics.fmu as FMI 2.0 FMUs in plain C (no "
                             "Python; binaries and sources/), and hydraulic_native.ssp with them (default: off, the "
                             "PythonFMU FMUs)")
    export.set_defaults(func=cmd_export)

    plot = sub.add_parser("plot", help="redraw the plots of a results folder")
    plot.add_argument("folder", metavar="DIR", help="a run's results folder (with results.csv)")
    plot.set_defaults(func=cmd_plot)

    bondgraph = sub.add_parser("bondgraph", help="print a unit's bond graph as Graphviz DOT")
    bondgraph.add_argument("unit", help="a unit with a bond graph, e.g. CraneHydraulics")
    bondgraph.add_argument("--c", action="store_true", help="print the generated C kernel instead of DOT")
    bondgraph.set_defaults(func=cmd_bondgraph)
    from orchestrator.cli.sweep_args import add_sweep_parser

    add_sweep_parser(sub)
    from orchestrator.cli.replay_args import add_replay_parsers

    add_replay_parsers(sub)
    from orchestrator.cli.archive_caps import add_archive_arguments

    add_archive_arguments(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _stop_on_sigterm()
    from orchestrator.cli.archive_caps import apply_archive_arguments

    apply_archive_arguments(args)
    try:
        profile_path = getattr(args, "profile", None)
        if profile_path:
            import cProfile

            _check_profile_path(profile_path)
            profiler = cProfile.Profile()
            try:
                return int(profiler.runcall(args.func, args) or 0)
            finally:
                profiler.dump_stats(profile_path)
                print(f"profile written to {profile_path} (read it with: python -m pstats {profile_path})",
                      file=sys.stderr)
        return int(args.func(args) or 0)
    except CranesimError as exc:
        print(f"cranesim: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("cranesim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


def _stop_on_sigterm() -> None:
    """SIGTERM outside a run (while loading, unpacking) ends the command as Ctrl-C does, so
    that its temporary folders are removed; a run installs its own handlers."""
    import signal

    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt("SIGTERM")

    try:
        signal.signal(signal.SIGTERM, stop)
    except ValueError:  # not the main thread (main() called from a worker)
        pass


def entry() -> None:
    """Console-script entry point: run, then leave without interpreter finalization (every
    result and summary is on disk by now; see :mod:`orchestrator.slaves.process`)."""
    end_process(main())

if __name__ == "__main__":
    entry()
