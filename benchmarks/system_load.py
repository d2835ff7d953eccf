"""Loading and instantiating big systems: N trivial components (TestGain, a chain g0 -> g1 -> ...).

For each N (default 1000 and 10000) it writes the SSD, then times, in one process each (a
fresh interpreter per N, so no cache of the previous N is warm): ``load_system`` (parse, the
XSD check, resolving and checking every component and connection), ``Execution.instantiate``
(one FMU instance per component) and ``initialize``, and one base step. Prints seconds and
the ratio of each phase's time per component at the largest N to the smallest: about 1 means
the phase is linear in N, about 10 (for 1000 -> 10000) means quadratic.

    python benchmarks/system_load.py [--sizes 1000 10000] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def write_chain(folder: Path, n: int, fmu: Path | None = None) -> Path:
    """An SSD of ``n`` TestGain components, each feeding the next (the FMU beside it; built
    from tests/fmus unless ``fmu`` names one)."""
    import shutil

    from orchestrator.crane.build import ensure_fmu_for_script
    from orchestrator.formats.ssp import (
        Component,
        Connection,
        Connector,
        Parameter,
        ParameterBinding,
        ParameterSet,
        SystemStructure,
        write_ssd,
    )

    if fmu is None:
        fmu = ensure_fmu_for_script(REPO / "tests" / "fmus" / "cranesim_test_gain.py")
    shutil.copy2(fmu, folder / "TestGain.fmu")
    comps, conns = [], []
    for i in range(n):
        c = Component(f"g{i}", "TestGain.fmu", step_size=0.01)
        c.connectors = [Connector("u", "input", "Real", None), Connector("y", "output", "Real", None)]
        c.bindings = [ParameterBinding(ParameterSet(f"g{i}_p", [Parameter("gain", "Real", 1.0)]))]
        comps.append(c)
        if i:
            conns.append(Connection(f"g{i - 1}", "y", f"g{i}", "u"))
    path = folder / "SystemStructure.ssd"
    write_ssd(SystemStructure("chain", "chain", comps, conns, 0.0, 0.02, 0.01), path)
    return path


def measure(path: Path) -> dict[str, float]:
    """Run in a child process: the phases' wall times for the system at ``path``."""
    from orchestrator.engine.master import Execution, JacobiAlgorithm
    from orchestrator.model.system import load_system

    times = {}
    started = time.perf_counter()
    system = load_system(path)
    times["load_s"] = time.perf_counter() - started
    execution = Execution(system, JacobiAlgorithm(), [], [], start_time=0.0, stop_time=0.02)
    started = time.perf_counter()
    execution.instantiate()
    times["instantiate_s"] = time.perf_counter() - started
    started = time.perf_counter()
    execution.initialize()
    times["initialize_s"] = time.perf_counter() - started
    started = time.perf_counter()
    execution.simulate_until(0.01)
    times["first_step_s"] = time.perf_counter() - started
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(measure(Path(args.child))))
        return
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            folder = Path(tmp) / str(n)
            folder.mkdir()
            path = write_chain(folder, n)
            env = dict(os.environ, CRANESIM_MAX_COMPONENTS=str(max(n, 1)))
            out = subprocess.run([sys.executable, __file__, "--child", str(path)], capture_output=True, text=True,
                                 env=env, check=True)
            results[n] = json.loads(out.stdout.strip().splitlines()[-1])
            row = results[n]
            print(f"{n:>6} components: load {row['load_s']:.2f} s, instantiate {row['instantiate_s']:.2f} s, "
                  f"initialize {row['initialize_s']:.2f} s, first step {row['first_step_s']:.3f} s", flush=True)
    small, large = min(results), max(results)
    if small != large:
        scale = large / small
        for phase in ("load_s", "instantiate_s", "initialize_s"):
            ratio = (results[large][phase] / large) / max(results[small][phase] / small, 1e-12)
            print(f"{phase[:-2]}: time per component at {large} / at {small} = {ratio:.2f} "
                  f"(1: linear, {scale:g}: quadratic)")
    print(f"load average: {os.getloadavg()[0]:.2f}")
    if args.json:
        print(json.dumps({str(n): r for n, r in results.items()}))


if __name__ == "__main__":
    main()
