"""Real-time pacing of a shipped system: lag behind the wall clock and end-time error.

Runs a shipped system (default: ideal) paced at a real-time factor (default 1) and prints
the pacer's figures: median / p99 / max lag, deadline misses, late episodes and their
causes, resyncs, end-time error, the share of wall time spent waiting (the headroom), and
per unit the worst step against its real-time budget. Optionally with the live view
serving (and a websocket client reading it) to see what the server thread costs.

    python benchmarks/realtime_pacing.py [--system ideal] [--seconds 10] [--rtf 1] [--live] [--json]

Figures, not asserts: the acceptance test is tests/test_realtime_pacing.py.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from orchestrator.realtime.realtime import RealTimePacer  # noqa: E402
from orchestrator.scenario.simulation import Simulation  # noqa: E402

_READER = """
import sys, time
from websockets.sync.client import connect
n = 0
with connect(sys.argv[1]) as ws:
    try:
        while True:
            ws.recv(timeout=30)
            n += 1
    except Exception:
        pass
print(n)
"""


def _reader(server, counts: dict) -> None:
    """A websocket client in its own process, as a browser would be (not competing for this
    process's GIL)."""
    server.ready.wait(30)
    proc = subprocess.run([sys.executable, "-c", _READER, f"ws://127.0.0.1:{server.port}/ws"],
                          capture_output=True, text=True, timeout=600)
    counts["frames"] = int(proc.stdout.strip() or 0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--system", default="ideal", help="a folder of scenarios/systems (default ideal)")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rtf", type=float, default=1.0)
    parser.add_argument("--live", action="store_true",
                        help="serve the live view, with one websocket client (another process)")
    parser.add_argument("--json", action="store_true", help="print the pacer's whole summary as JSON")
    args = parser.parse_args()
    ssd = REPO / "scenarios" / "systems" / args.system / "SystemStructure.ssd"
    sim = Simulation.from_ssd(ssd, parameters={"ship.sea.kind": 1, "ship.heave.amplitude": 1.0})
    pacer = RealTimePacer(args.rtf)
    observers: list = []
    counts: dict = {}
    reader = None
    server = None
    if args.live:
        from orchestrator.realtime.live import LiveServer

        server = LiveServer(port=0, pacer=pacer)
        observers.append(server)
        reader = threading.Thread(target=_reader, args=(server, counts), daemon=True)
        reader.start()
    observers.append(pacer)
    started = time.perf_counter()
    result = sim.run(stop_time=args.seconds, observers=observers, keep_in_memory=False)
    total = time.perf_counter() - started
    if reader is not None:
        reader.join(timeout=30)
    s = pacer.summary()
    if args.json:
        print(json.dumps(s, indent=2))
        return 0 if result.ok else 1
    lag = s["lag_s"]
    print(f"{args.system}: {args.seconds:g} s at RTF {args.rtf:g}, status {result.status}"
          f"{' with the live view' if args.live else ''}")
    print(f"  loop wall time     {result.summary['loop_wall_time_s']:.4f} s (run() with loading and "
          f"initialization {total:.2f} s)")
    print(f"  end-time error     {1e3 * s['end_time_error_s']:+.3f} ms "
          f"({100 * s['end_time_error_s'] / (args.seconds / args.rtf):+.4f} %)")
    print(f"  lag median / p99 / max   {1e3 * lag['median']:.4f} / {1e3 * lag['p99']:.3f} / "
          f"{1e3 * lag['max']:.2f} ms")
    print(f"  deadline misses    {s['deadline_misses']} of {s['paced_steps']} steps, in {s['late_episodes']} "
          f"episode(s); resyncs {s['resyncs']}")
    causes: dict[str, int] = {}
    for ep in s["worst_late_episodes"]:
        causes[ep["cause"]] = causes.get(ep["cause"], 0) + 1
    if causes:
        print(f"  worst {len(s['worst_late_episodes'])} episodes by cause: {causes}")
    print(f"  waiting share      {100 * s['waiting_share']:.1f} % of wall time (headroom)")
    for name, u in s["units"].items():
        print(f"  {name:10s} budget {1e3 * u['budget_s']:6.2f} ms  worst step {1e3 * u['worst_step_s']:7.3f} ms "
              f"({u['worst_over_budget']:.2f} x budget at t={u['worst_at_time']})  over budget "
              f"{u['over_budget_steps']} of {u['steps']}")
    if server is not None:
        print(f"  live view: {server.summary()}, client read {counts.get('frames', 0)} frames")
    return 0 if result.ok else 1


if __name__ == "__main__":
    from orchestrator.slaves.process import end_process

    end_process(main())  # results printed: skip PythonFMU's exit-time clean-up
