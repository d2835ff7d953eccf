"""Real-time factor of the full systems, side by side in one run:

- cranesim's master in FMU mode (the default and the reference),
- cranesim's master with the in-process fast path (``--direct``),
- libcosim (libcosimpy) on the same ``.ssp`` with the same step sizes,
- the unit models called directly in one plain Python loop, no FMI, no master (the floor),
- the system's shipped scenario (``recovery.yaml``, ``demo.yaml``) over the same time in FMU
  mode: operator timelines, events, results.csv and energy bookkeeping included.

    python benchmarks/system.py [--stop-time 20] [--systems hydraulic ideal] [--repeat 1]

With ``--repeat N`` every mode runs N times, interleaved, and the fastest run of each counts
(the machines here are shared: the minimum is the least disturbed measurement).

Prints a table and, as its last line, one JSON object with ``rtf_full``, ``rtf_ideal``,
``ratio_vs_libcosim`` (our wall time over libcosim's, full system), ``overhead_share``
(time outside unit calls over total, full system), ``peak_rss_mb``, per-unit shares and, per
system, ``direct_master_us_per_unit_step`` (the fast path's time outside unit calls per unit-step),
``rtf_scenario`` and ``scenario_overhead_share``.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from orchestrator.libcosim_runner import run_libcosim  # noqa: E402
from orchestrator.shipped import SYSTEMS_DIR, available  # noqa: E402
from orchestrator.simulation import Simulation  # noqa: E402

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
    from orchestrator.scenario import Scenario

    with tempfile.TemporaryDirectory() as tmp:
        result = Scenario.load(path).run(Path(tmp) / "out", stop_time=stop, plots=False)[0]
    assert result.ok, result.summary["error"]
    return result.summary


def plain_loop(ssd: Path, stop: float) -> float:
    """The floor: the slave objects stepped in a bare loop, values copied attribute to attribute."""
    from orchestrator.direct import DirectSlave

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
        from orchestrator.build import ensure_fmu
        from orchestrator.ssp import Parameter, ParameterBinding, ParameterSet, read_ssd, write_ssd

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


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--stop-time", type=float, default=20.0)
    parser.add_argument("--systems", nargs="+", default=["hydraulic", "ideal"])
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    stop = args.stop_time
    shipped = available()
    report: dict = {"stop_time_s": stop}
    print(f"{'system':<10} {'mode':<14} {'wall s':>8} {'RTF':>7} {'overhead':>9}")
    for name in args.systems:
        if name not in shipped:
            print(f"{name:<10} (not available in this checkout: a unit is missing)")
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
    full = report.get("hydraulic", {})
    ideal = report.get("ideal", {})
    report.update({"rtf_full": full.get("rtf"), "rtf_ideal": ideal.get("rtf"),
                   "ratio_vs_libcosim": full.get("ratio_vs_libcosim", ideal.get("ratio_vs_libcosim")),
                   "overhead_share": full.get("overhead_share", ideal.get("overhead_share")),
                   "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024})
    print(json.dumps(report))


if __name__ == "__main__":
    from orchestrator.process import end_process

    main()
    end_process(0)  # results printed: skip PythonFMU's exit-time clean-up
