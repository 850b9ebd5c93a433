#!/usr/bin/env python3
"""Per-frame cost of MonitorSuite.evaluate called from Python against the same call made from C++.

    PYTHONPATH=build/python taskset -c 0 /usr/bin/python3 bench/python_evaluate_bench.py [--data SPLIT]

For each of --frames frames of a split (default: a 4 x 5 studio split generated with build/bin/posewatch into a
temporary folder), the same frame is evaluated --calls times in a C++ loop (posewatch._time_cpp_evaluate: no
Python per call) and --calls times in a Python loop (suite.evaluate with numpy arguments, as an evaluation loop
calls it: image view, vertices / camera / betas converted, FrameVerdict returned), alternating, --repeats
times. Reported: the median over repeats of the mean per-frame process CPU time of each, and the overhead of Python
over C++ per frame. One thread for OpenCV and posewatch (run under taskset -c 0 for a steady figure).
"""
import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import posewatch
from posewatch import _posewatch


def make_split(cli, out):
    subprocess.run([cli, "--quiet", "synth", "--domain", "studio", "--sequences", "4", "--frames", "5", "--seed",
                    "5", "--out", out, "--procedural-backgrounds"], check=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", help="split directory (default: generate one)")
    ap.add_argument("--cli", default=os.path.join(os.path.dirname(__file__), "..", "build", "bin", "posewatch"))
    ap.add_argument("--monitors", default="feature,canny,time", help="suite (default: the classical monitors)")
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--calls", type=int, default=50, help="evaluations per frame and loop")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    posewatch.set_threads(1)
    tmp = None
    data = args.data
    if data is None:
        tmp = tempfile.mkdtemp(prefix="pw_bench_")
        data = os.path.join(tmp, "studio")
        make_split(args.cli, data)
    try:
        ds = posewatch.Dataset.open(data)
        suite = posewatch.MonitorSuite(monitors=args.monitors, body_model=ds.body_model)
        frames = []
        for i in range(min(args.frames, len(ds))):
            s, p = ds.sample(i), ds.prediction(i)
            frames.append((ds.image(i), s["center"], s["scale"], p["vertices"], p["camera"], p["betas"], 1))
        cpp, py = [], []
        for _ in range(args.repeats):
            t_cpp = t_py = 0.0
            for f in frames:
                # Process CPU time, not wall time: the development machine is shared and loaded, and CPU time is
                # what a frame costs (posewatch runs the call on this thread; OpenCV's pool is included).
                c0 = time.process_time()
                _posewatch._time_cpp_evaluate(suite, *f, posewatch.StreamState(), args.calls)
                t_cpp += time.process_time() - c0
                state = posewatch.StreamState()
                c0 = time.process_time()
                for _ in range(args.calls):
                    suite.evaluate(*f, state)
                t_py += time.process_time() - c0
            n = len(frames) * args.calls
            cpp.append(1e3 * t_cpp / n)
            py.append(1e3 * t_py / n)
        c, p = statistics.median(cpp), statistics.median(py)
        print(f"suite [{args.monitors}], {len(frames)} frames x {args.calls} calls x {args.repeats} repeats "
              f"(load {os.getloadavg()[0]:.1f})")
        print(f"  C++ loop     {c:.3f} ms CPU/frame  (repeats: {', '.join(f'{x:.3f}' for x in cpp)})")
        print(f"  Python loop  {p:.3f} ms CPU/frame  (repeats: {', '.join(f'{x:.3f}' for x in py)})")
        print(f"  overhead     {1e3 * (p - c):+.1f} us/frame = {100 * (p - c) / c:+.2f} %")
    finally:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
