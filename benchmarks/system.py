"""Real-time factor of the full systems, side by side in one run:

- cranesim's master in FMU mode (the default and the reference),
- cranesim's master with the in-process fast path (``--direct``),
- libcosim (libcosimpy) on the same ``.ssp`` with the same step sizes,
- the unit models called directly in one plain Python loop, no FMI, no master (the floor),
- the system's shipped scenario (``recovery.yaml``, ``demo.yaml``) over the same time in FMU
  mode: operator timelines, events, results.csv and energy bookkeeping included;
- the scenario rows: ``recovery.yaml`` and ``hydraulic_lift.yaml`` (full hydraulics) and
  ``demo.yaml`` (ideal actuators) over their first ``--scenario-time`` seconds (30), each in
  FMU mode and with ``--direct``, each run in a
  child process (``benchmarks/scenario_rtf.py``); with ``--baseline REV`` the same rows also run
  with commit REV's code, checked out into a git worktree under a temporary folder (removed
  after), alternating with the working tree's runs, and each row prints its speedup.

    python benchmarks/system.py [--stop-time 20] [--systems hydraulic ideal] [--repeat 1]
                                [--scenario-time 30] [--baseline REV]

With ``--repeat N`` every mode runs N times, interleaved, and the fastest run of each counts
(the machines here are shared: the minimum is the least disturbed measurement).

Prints a table and, as its last line, one JSON object with ``rtf_full``, ``rtf_ideal``,
``ratio_vs_libcosim`` (our wall time over libcosim's, full system), ``overhead_share``
(time outside unit calls over total, full system), ``peak_rss_mb``, per-unit shares and, per
system, ``direct_master_us_per_unit_step`` (the fast path's time outside unit calls per unit-step),
``rtf_scenario`` and ``scenario_overhead_share``; from the scenario rows ``rtf_recovery``,
``rtf_recovery_direct``, ``speedup_recovery_vs_baseline`` and
``speedup_recovery_direct_vs_baseline`` (both against the baseline's FMU mode; null without
``--baseline``), per row ``scenarios`` and, per hydraulic unit in ``recovery.yaml``,
``compute_off_critical_path``: its FMU-mode time per step over its PythonFMU floor (a trivial
unit with the same connected inputs and outputs, ``benchmarks/pythonfmu_floor.py``) plus its
kernel time (the unit's step in ``--direct``, no FMI), measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from orchestrator.crane.shipped import SHIPPED, SYSTEMS_DIR  # noqa: E402
from orchestrator.scenario.simulation import Simulation  # noqa: E402
from orchestrator.verify.libcosim_runner import run_libcosim  # noqa: E402

# A representative load: the paper's 1 m / 10 s heave with the crane holding the payload.
PARAMETERS = {"ship.sea.kind": 1, "ship.heave.amplitude": 1.0, "ship.heave.period": 10.0}


def run_ours(ssd: Path, stop: float, direct: bool) -> dict:
    sim = Simulation.from_ssd(ssd, PARAMETERS, direct=direct)
    result = sim.run(stop_time=stop, keep_in_memory=False)
    assert result.ok, result.summary["error"]
    return result.summary


# Each system's shipped scenario: operator timelines, events, results.csv, KPIs (FMU mode).
SCENARIOS = {"hydraulic": REPO / "scenarios" / "recovery.yaml", "ideal": REPO / "scenarios" / "demo.yaml"}


def run_scenario(path: Path, stop: float) -> dict:
    from orchestrator.scenario.scenario import Scenario

    with tempfile.TemporaryDirectory() as tmp:
        result = Scenario.load(path).run(Path(tmp) / "out", stop_time=stop, plots=False)[0]
    assert result.ok, result.summary["error"]
    return result.summary


def plain_loop(ssd: Path, stop: float) -> float:
    """The floor: the slave objects stepped in a bare loop, values copied attribute to attribute."""
    from orchestrator.slaves.direct import DirectSlave

    system = Simulation.from_ssd(ssd, PARAMETERS).system
    objects = {}
    for name, unit in system.units.items():
        slave = DirectSlave(unit.model_description, unit.unzip_dir, name)
        slave.instantiate()
        for var, value in unit.start_values.items():
            setattr(slave.slave, slave._attr[unit.variables[var].vr], value)
        slave.setup_experiment(0.0, None)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        objects[name] = (slave.slave, slave._attr, unit)
    copies = []
    for c in system.connections:
        src, src_attr, src_unit = objects[c.source]
        dst, dst_attr, dst_unit = objects[c.target]
        copies.append((dst, dst_attr[dst_unit.variables[c.target_variable].vr], src,
                       src_attr[src_unit.variables[c.source_variable].vr]))
    units = [(objects[n][0], u.decimation, u.decimation * system.base_step) for n, u in system.units.items()]
    base = system.base_step
    n_steps = int(round(stop / base))
    started = time.perf_counter()
    for k in range(n_steps):
        t = k * base
        for obj, decimation, h in units:
            if k % decimation == 0:
                obj.do_step(t, h)
        for dst, dst_attr, src, src_attr in copies:
            setattr(dst, dst_attr, getattr(src, src_attr))
    return time.perf_counter() - started


def libcosim_wall(ssd: Path, stop: float) -> float:
    """libcosim on the same system and parameters (the FMUs copied beside a copy of the SSD)."""
    with tempfile.TemporaryDirectory() as tmp:
        from orchestrator.crane.build import ensure_fmu
        from orchestrator.formats.ssp import Parameter, ParameterBinding, ParameterSet, read_ssd, write_ssd

        fmus = {Path(c.source).stem: ensure_fmu(Path(c.source).stem)
                for c in Simulation.from_ssd(ssd).system.structure.components}
        # The same parameters for libcosim: bound in a copy of the system beside the FMUs.
        structure = read_ssd(ssd)
        ship = structure.component("ship")
        ship.bindings.append(ParameterBinding(ParameterSet("bench", [
            Parameter(k.split(".", 1)[1], "Integer" if isinstance(v, int) else "Real", v)
            for k, v in PARAMETERS.items()])))
        folder = Path(tmp) / "lc"
        folder.mkdir()
        for model, path in fmus.items():
            (folder / f"{model}.fmu").write_bytes(path.read_bytes())
        write_ssd(structure, folder / "SystemStructure.ssd")
        return float(run_libcosim(folder / "SystemStructure.ssd", stop, variables=[])["__wall_s"])


def _master_us_per_unit_step(summary: dict) -> float:
    units = summary["units"].values()
    outside = summary["loop_wall_time_s"] - sum(u["seconds"] for u in units)
    return 1e6 * outside / sum(u["steps"] for u in units)


def _faster(best: dict | None, summary: dict) -> dict:
    return summary if best is None or summary["loop_wall_time_s"] < best["loop_wall_time_s"] else best


# The scenario rows: each scenario in both modes, with the working tree and the baseline; the
# full-hydraulics cases, and demo.yaml (ideal actuators) for the no-regression check.
SCENARIO_ROWS = {"recovery.yaml": "hydraulic", "hydraulic_lift.yaml": "hydraulic", "demo.yaml": "ideal"}
HYDRAULIC_UNITS = ("hydraulics", "winch")


def scenario_child(repo: Path, scenario: str, stop: float, direct: bool) -> dict:
    """One scenario row run by ``benchmarks/scenario_rtf.py`` with ``repo``'s code."""
    command = [sys.executable, str(REPO / "benchmarks" / "scenario_rtf.py"), "--repo", str(repo), scenario,
               "--stop-time", repr(stop)] + (["--direct"] if direct else [])
    proc = subprocess.run(command, capture_output=True, text=True, cwd=repo)
    if proc.returncode != 0:
        raise SystemExit(f"{scenario} ({'direct' if direct else 'fmu'}) with {repo} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


class BaselineCheckout:
    """Commit ``rev`` checked out (detached) into a git worktree under a temporary folder."""

    def __init__(self, rev: str) -> None:
        self.rev = rev
        self._tmp = Path(tempfile.mkdtemp(prefix="cranesim_baseline_"))
        self.path = self._tmp / "checkout"

    def __enter__(self) -> BaselineCheckout:
        try:
            self.commit = _git("rev-parse", "--verify", f"{self.rev}^{{commit}}")
            _git("worktree", "add", "--detach", str(self.path), self.commit)
        except BaseException:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            _git("worktree", "remove", "--force", str(self.path))
        except SystemExit:
            pass  # the folder goes below either way; prune forgets the worktree then
        shutil.rmtree(self._tmp, ignore_errors=True)
        try:
            _git("worktree", "prune")
        except SystemExit:
            pass


def _git(*args: str) -> str:
    proc = subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"git {' '.join(args)}: {proc.stderr.strip()}")
    return proc.stdout.strip()


def _us_per_step(row: dict, unit: str) -> float:
    u = row["units"][unit]
    return 1e6 * u["seconds"] / u["steps"]


def scenario_rows(stop: float, repeat: int, baseline: str | None, systems: set[str]) -> dict:
    """The scenario rows of these systems, interleaved (working tree, baseline, next mode ...);
    the fastest of ``repeat`` runs of each counts."""
    best: dict[tuple[str, str, str], dict] = {}
    scenarios = [name for name, system in SCENARIO_ROWS.items() if system in systems]

    def run_all(checkouts: dict[str, Path]) -> None:
        for _ in range(repeat):
            for scenario in scenarios:
                for mode in ("fmu", "direct"):
                    for side, repo in checkouts.items():
                        row = scenario_child(repo, scenario, stop, mode == "direct")
                        key = (scenario, mode, side)
                        if key not in best or row["loop_wall_time_s"] < best[key]["loop_wall_time_s"]:
                            best[key] = row

    commit = None
    if baseline is None:
        run_all({"ours": REPO})
    else:
        with BaselineCheckout(baseline) as checkout:
            commit = checkout.commit
            run_all({"ours": REPO, "baseline": checkout.path})
    rows: dict = {"baseline": commit, "stop_time_s": stop}
    print(f"\nscenarios, first {stop:g} s"
          + (f", against {baseline} ({commit[:10]})" if commit else ""))
    print(f"{'scenario':<20} {'mode':<7} {'RTF':>7} {'baseline':>9} {'speedup':>8} {'vs base fmu':>12} "
          f"{'cpu':>8} {'cpu vs fmu':>12}")
    for scenario in scenarios:
        base_fmu = best.get((scenario, "fmu", "baseline"))
        for mode in ("fmu", "direct"):
            ours, base = best[(scenario, mode, "ours")], best.get((scenario, mode, "baseline"))
            entry = {"rtf": stop / ours["loop_wall_time_s"], "cpu_s": ours["cpu_s"]}
            if base is not None:
                entry["rtf_baseline"] = stop / base["loop_wall_time_s"]
                entry["speedup"] = base["loop_wall_time_s"] / ours["loop_wall_time_s"]
                entry["speedup_vs_baseline_fmu"] = base_fmu["loop_wall_time_s"] / ours["loop_wall_time_s"]
                # the same ratios in CPU time (the whole run, set-up included), which other work
                # on a shared machine disturbs less than the wall clock
                entry["cpu_s_baseline"] = base["cpu_s"]
                entry["cpu_speedup"] = base["cpu_s"] / ours["cpu_s"]
                entry["cpu_speedup_vs_baseline_fmu"] = base_fmu["cpu_s"] / ours["cpu_s"]
            rows[f"{Path(scenario).stem}_{mode}"] = entry
            against = (f"{entry['rtf_baseline']:>9.2f} {entry['speedup']:>7.2f}x "
                       f"{entry['speedup_vs_baseline_fmu']:>11.2f}x {entry['cpu_speedup']:>7.2f}x "
                       f"{entry['cpu_speedup_vs_baseline_fmu']:>11.2f}x") if base is not None else \
                f"{'-':>9} {'-':>8} {'-':>12}"
            print(f"{scenario:<20} {mode:<7} {entry['rtf']:>7.2f} {against}")
    rows["compute_off_critical_path"] = critical_path(best[("recovery.yaml", "fmu", "ours")],
                                                      best[("recovery.yaml", "direct", "ours")])
    return rows


def critical_path(fmu: dict, direct: dict) -> dict:
    """Per hydraulic unit: FMU-mode time per step over (its PythonFMU floor + its kernel time)."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    from pythonfmu_floor import connected_counts, floor_costs

    counts = connected_counts(Simulation.from_ssd(SYSTEMS_DIR / "hydraulic" / "SystemStructure.ssd").system)
    out = {}
    print(f"{'unit (recovery)':<20} {'fmu us':>8} {'floor us':>9} {'kernel us':>10} {'fmu/(floor+kernel)':>19}")
    for unit in HYDRAULIC_UNITS:
        floor = floor_costs(*counts[unit])["total_us"]
        fmu_us, kernel_us = _us_per_step(fmu, unit), _us_per_step(direct, unit)
        ratio = fmu_us / (floor + kernel_us)
        out[unit] = {"fmu_us": fmu_us, "floor_us": floor, "kernel_us": kernel_us, "ratio": ratio,
                     "inputs": counts[unit][0], "outputs": counts[unit][1]}
        print(f"{unit:<20} {fmu_us:>8.2f} {floor:>9.2f} {kernel_us:>10.2f} {ratio:>19.2f}")
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--stop-time", type=float, default=20.0)
    parser.add_argument("--systems", nargs="+", default=["hydraulic", "ideal"])
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--scenario-time", type=float, default=30.0,
                        help="seconds of recovery.yaml and hydraulic_lift.yaml in the scenario rows")
    parser.add_argument("--baseline", metavar="REV", help="also run the scenario rows with this commit's code")
    parser.add_argument("--rows-only", action="store_true", help="only the scenario rows (no steady-load systems)")
    args = parser.parse_args()
    stop = args.stop_time
    shipped = set(SHIPPED)
    report: dict = {"stop_time_s": stop}
    print(f"{'system':<10} {'mode':<14} {'wall s':>8} {'RTF':>7} {'overhead':>9}")
    for name in [] if args.rows_only else args.systems:
        if name not in shipped:
            print(f"{name:<10} (not a shipped system: {', '.join(sorted(shipped))})")
            continue
        ssd = SYSTEMS_DIR / name / "SystemStructure.ssd"
        fmu = direct = scenario = None
        lc_wall = floor = float("inf")
        for _ in range(args.repeat):
            fmu = _faster(fmu, run_ours(ssd, stop, direct=False))
            direct = _faster(direct, run_ours(ssd, stop, direct=True))
            lc_wall = min(lc_wall, libcosim_wall(ssd, stop))
            floor = min(floor, plain_loop(ssd, stop))
            scenario = _faster(scenario, run_scenario(SCENARIOS[name], stop))
        rows = [("fmu", fmu["loop_wall_time_s"], fmu["master_overhead_share"]),
                ("direct", direct["loop_wall_time_s"], direct["master_overhead_share"]),
                ("libcosim", lc_wall, None), ("floor", floor, None),
                (SCENARIOS[name].name, scenario["loop_wall_time_s"], scenario["master_overhead_share"])]
        for mode, wall, overhead in rows:
            share = f"{100 * overhead:8.1f}%" if overhead is not None else f"{'-':>9}"
            print(f"{name:<10} {mode:<14} {wall:>8.2f} {stop / wall:>7.1f} {share}")
        total_unit = sum(u["seconds"] for u in fmu["units"].values())
        shares = {u: round(v["seconds"] / fmu["loop_wall_time_s"], 3) for u, v in fmu["units"].items()}
        print(f"{'':<10} per-unit share of wall time (fmu mode): {shares}; units total "
              f"{total_unit / fmu['loop_wall_time_s']:.1%}")
        print(f"{'':<10} ratios: ours/libcosim {fmu['loop_wall_time_s'] / lc_wall:.2f}, "
              f"direct/libcosim {direct['loop_wall_time_s'] / lc_wall:.2f}, ours/floor "
              f"{fmu['loop_wall_time_s'] / floor:.2f}, direct/floor {direct['loop_wall_time_s'] / floor:.2f}")
        report[name] = {"rtf": stop / fmu["loop_wall_time_s"], "rtf_direct": stop / direct["loop_wall_time_s"],
                        "rtf_libcosim": stop / lc_wall, "rtf_floor": stop / floor,
                        "ratio_vs_libcosim": fmu["loop_wall_time_s"] / lc_wall,
                        "overhead_share": fmu["master_overhead_share"], "unit_shares": shares,
                        "direct_master_us_per_unit_step": _master_us_per_unit_step(direct),
                        "scenario": SCENARIOS[name].name, "rtf_scenario": stop / scenario["loop_wall_time_s"],
                        "scenario_overhead_share": scenario["master_overhead_share"]}
    if "hydraulic" in shipped and "hydraulic" in args.systems:
        rows = report["scenario_rows"] = scenario_rows(args.scenario_time, args.repeat, args.baseline,
                                                       set(shipped) & set(args.systems))
        report.update({"rtf_recovery": rows["recovery_fmu"]["rtf"],
                       "rtf_recovery_direct": rows["recovery_direct"]["rtf"],
                       "speedup_recovery_vs_baseline": rows["recovery_fmu"].get("speedup_vs_baseline_fmu"),
                       "speedup_recovery_direct_vs_baseline": rows["recovery_direct"].get("speedup_vs_baseline_fmu"),
                       "compute_off_critical_path": {u: v["ratio"] for u, v in
                                                     rows["compute_off_critical_path"].items()}})
    full = report.get("hydraulic", {})
    ideal = report.get("ideal", {})
    report.update({"rtf_full": full.get("rtf"), "rtf_ideal": ideal.get("rtf"),
                   "ratio_vs_libcosim": full.get("ratio_vs_libcosim", ideal.get("ratio_vs_libcosim")),
                   "overhead_share": full.get("overhead_share", ideal.get("overhead_share")),
                   "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024})
    print(json.dumps(report))


if __name__ == "__main__":
    from orchestrator.slaves.process import end_process

    main()
    end_process(0)  # results printed: skip PythonFMU's exit-time clean-up
