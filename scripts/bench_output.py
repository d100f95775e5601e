"""Output speed: time spent writing against time spent tracking, as a table and JSON.

    .venv/bin/python scripts/bench_output.py [--reps 2] [--only channel pipe]
        [--pipe-end-time 3] [--out bench_out/bench_output.json]

Runs (``track.run_case``, kernels loaded once beforehand so compilation is not timed):

- ``channel``: ``python -m cfpd_foam.track foam_cases/channel --model tracer --n 20000``
  (the README's example: 101 outputs, tracks of 10^4 particles);
- ``pipe``: 10^5 Brownian particles in the pipe with its trackProperties (writeInterval
  0.1 s), endTime ``--pipe-end-time``.

Each configuration runs with all outputs (H5MD frames, position frames, tracks.vtp,
checkpoints) and with ``output.{tracks,positions,hdf5}`` false (checkpoints only), the two
interleaved so that a change of load on a shared machine hits both alike.  Reported per
run: tracking time (kernel calls), writing time (everything the recorder writes, by part)
and their ratio, in wall time and in process CPU time; an idle-machine estimate
write_cpu / (tracking_cpu / threads) (the kernel on every thread, perfect scaling: an upper
bound of the wall ratio); and the wall time of the run with outputs over the one without.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CONFIGS = {
    "channel": (ROOT / "foam_cases" / "channel",
                {"model": "tracer", "nParticles": "20000"}),
    "pipe": (ROOT / "foam_cases" / "pipe", {"nParticles": "100000"}),
}
NO_OUTPUT = {"output.tracks": "false", "output.positions": "false", "output.hdf5": "false"}


def one(case: Path, over: dict, name: str) -> dict:
    """One run; returns its timings and wall time [s]."""
    from cfpd_foam.track import run_case

    t0 = time.perf_counter()
    run_dir, summary = run_case(case, {**over, "name": name}, overwrite=True)
    wall = time.perf_counter() - t0
    tm = summary["timings"]
    shutil.rmtree(run_dir)
    return {"wall_s": wall, "tracking_s": tm["tracking_s"], "write_s": tm["write_s"],
            "tracking_cpu_s": tm["tracking_cpu_s"], "write_cpu_s": tm["write_cpu_s"],
            "write_parts": tm.get("write_parts", {}), "read_case_s": tm["read_case_s"],
            "inject_s": tm["inject_s"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--only", nargs="+", choices=list(CONFIGS), default=list(CONFIGS))
    ap.add_argument("--pipe-end-time", type=float, default=3.0)
    ap.add_argument("--out", type=Path, default=Path("bench_out/bench_output.json"))
    args = ap.parse_args()
    import numba

    threads = numba.get_num_threads()
    rows = []
    for rep in range(args.reps + 1):  # rep 0: warm-up (kernels, caches), not reported
        for key in args.only:
            case, over = CONFIGS[key]
            over = dict(over)
            if key == "pipe":
                over["endTime"] = str(args.pipe_end_time)
            if rep == 0:
                one(case, {**over, "endTime": "0.05", "writeInterval": "0.01"}, "bench_warm")
                continue
            for outputs in (True, False) if rep % 2 else (False, True):
                o = over if outputs else {**over, **NO_OUTPUT}
                r = one(case, o, f"bench_{key}")
                r.update(config=key, outputs=outputs, rep=rep)
                rows.append(r)
                print(f"  {key:8s} rep {rep} outputs {outputs!s:5s}: tracking "
                      f"{r['tracking_s']:7.2f} s (cpu {r['tracking_cpu_s']:7.2f}), writing "
                      f"{r['write_s']:6.2f} s (cpu {r['write_cpu_s']:6.2f}), wall "
                      f"{r['wall_s']:7.2f} s", flush=True)
    table = []
    for key in args.only:
        on = [r for r in rows if r["config"] == key and r["outputs"]]
        off = [r for r in rows if r["config"] == key and not r["outputs"]]
        ratio = [r["write_s"] / r["tracking_s"] for r in on]
        cpu = [r["write_cpu_s"] / r["tracking_cpu_s"] for r in on]
        # on an idle machine the kernel runs on every thread and writing on one: the wall
        # ratio is at most write_cpu / (tracking_cpu / threads) (perfect kernel scaling)
        idle = [r["write_cpu_s"] / (r["tracking_cpu_s"] / threads) for r in on]
        wall = [a["wall_s"] / b["wall_s"] for a, b in zip(on, off, strict=True)]
        parts = {p: statistics.median(r["write_parts"].get(p, 0.0) for r in on)
                 for p in on[0]["write_parts"]}
        table.append({"config": key, "write_over_tracking_median": statistics.median(ratio),
                      "cpu_write_over_tracking": cpu, "idle_estimate_write_over_tracking": idle,
                      "write_over_tracking": ratio, "wall_on_over_off": wall,
                      "tracking_s_median": statistics.median(r["tracking_s"] for r in on),
                      "write_s_median": statistics.median(r["write_s"] for r in on),
                      "write_parts_median_s": parts})
    print(f"\n{'config':8s} {'tracking [s]':>12s} {'writing [s]':>11s} {'write/track':>11s} "
          f"{'cpu w/t':>8s} {'idle est.':>9s} {'wall on/off':>11s}   writing by part [s]")
    for t in table:
        parts = ", ".join(f"{k[:-2]} {v:.2f}" for k, v in t["write_parts_median_s"].items())
        print(f"{t['config']:8s} {t['tracking_s_median']:12.2f} {t['write_s_median']:11.2f} "
              f"{100 * t['write_over_tracking_median']:10.1f}% "
              f"{100 * statistics.median(t['cpu_write_over_tracking']):7.1f}% "
              f"{100 * statistics.median(t['idle_estimate_write_over_tracking']):8.1f}% "
              f"{statistics.median(t['wall_on_over_off']):11.3f}   {parts}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    info = {"machine": platform.node(), "cpus": os.cpu_count(), "python": platform.python_version(),
            "note": "shared machine: ratios of interleaved runs, absolute times vary with load",
            "reps": args.reps, "pipe_end_time_s": args.pipe_end_time, "threads": threads}
    args.out.write_text(json.dumps({"info": info, "table": table, "runs": rows}, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
