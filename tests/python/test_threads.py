"""The GIL is released while posewatch works; reference counts and memory stay flat over 10 000 evaluations.

The machine these tests run on may be shared and loaded, so nothing here asserts a wall-clock speed-up that
load could take away. The GIL test asserts what only a released GIL allows: another Python thread runs Python
code while a posewatch call is in progress. The speed-up of two scoring threads is asserted only when the
machine has a free core (load average below cores - 1) and is otherwise skipped with the measured numbers.
"""
import gc
import os
import sys
import threading
import time

import numpy as np
import pytest

import posewatch

MONITORS = ["feature", "canny", "time"]


def rss_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def spin_while(call):
    """Runs call() on this thread while another thread records time.perf_counter() in a Python loop.
    Returns (call_start, call_end, samples)."""
    samples, stop = [], threading.Event()

    def spinner():
        while not stop.is_set():
            samples.append(time.perf_counter())
            for _ in range(200):  # a little pure-Python work between samples
                pass

    t = threading.Thread(target=spinner)
    t.start()
    time.sleep(0.05)  # the spinner is running
    start = time.perf_counter()
    call()
    end = time.perf_counter()
    stop.set()
    t.join()
    return start, end, samples


@pytest.mark.parametrize("which", ["score", "evaluate_batch", "losses", "forward"])
def test_other_python_threads_run_while_posewatch_works(studio, which):
    n = len(studio)
    frames = [dict(s=studio.sample(i), p=studio.prediction(i)) for i in range(n)]
    suite = posewatch.MonitorSuite(monitors=MONITORS)
    images = [studio.image(i) for i in range(n)]
    verts = np.stack([f["p"]["vertices"] for f in frames])
    cams = np.stack([f["p"]["camera"] for f in frames])
    centers = np.stack([f["s"]["center"] for f in frames])
    scales = np.array([f["s"]["scale"] for f in frames])
    masks = [studio.mask(i) for i in range(n)]
    pose = np.random.default_rng(1).normal(size=(3000, 72)).astype(np.float32) * 0.2

    def forward():
        posewatch.set_threads(1)
        try:
            posewatch.BodyModel.builtin().forward(pose)
        finally:
            posewatch.set_threads(0)

    calls = {
        "score": lambda: posewatch.score(studio, monitors=MONITORS, threads=1),
        "evaluate_batch": lambda: [suite.evaluate_batch(images, centers, scales, verts, cams, threads=1)
                                   for _ in range(2)],
        "losses": lambda: [posewatch.losses(verts, cams, centers, scales, gt_mask=masks, threads=1)
                           for _ in range(12)],
        "forward": forward,
    }
    start, end, samples = spin_while(calls[which])
    duration = end - start
    assert duration > 0.05, f"{which} took only {duration:.3f} s: too short to tell"
    # Samples strictly inside the call (its first and last 10 % excluded, where Python code runs anyway).
    inside = [s for s in samples if start + 0.1 * duration < s < end - 0.1 * duration]
    assert inside, f"no Python thread ran during the {duration:.2f} s of {which}: the GIL was held"


def test_two_threads_score_concurrently_faster_than_serially(studio):
    def one():
        posewatch.score(studio, monitors=MONITORS, threads=1, check_images=False)

    one()  # warm caches
    t0 = time.perf_counter()
    one()
    one()
    serial = time.perf_counter() - t0
    threads = [threading.Thread(target=one) for _ in range(2)]
    cpu0, t0 = time.process_time(), time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    concurrent = time.perf_counter() - t0
    cpu = time.process_time() - cpu0
    msg = (f"serial {serial:.2f} s, concurrent {concurrent:.2f} s, CPU during the concurrent run {cpu:.2f} s "
           f"(load {os.getloadavg()[0]:.1f}, {os.cpu_count()} cores)")
    print(msg)
    if os.cpu_count() < 2 or os.getloadavg()[0] > os.cpu_count() - 1:
        pytest.skip("no free core to show a speed-up: " + msg)
    # Two cores running at once: either the wall time drops or the process used more CPU than wall time.
    assert concurrent < 0.85 * serial or cpu > 1.2 * concurrent, msg


def test_ten_thousand_evaluations_leak_neither_references_nor_memory(studio):
    suite = posewatch.MonitorSuite(monitors=["time"])  # cheap monitor: the loop measures the binding
    s, p = studio.sample(0), studio.prediction(0)
    image, center, verts, cam, betas = studio.image(0), s["center"], p["vertices"], p["camera"], p["betas"]
    state = posewatch.StreamState()
    args = (image, center, s["scale"], verts, cam, betas, 7, state)

    def loop(k):
        for _ in range(k):
            v = suite.evaluate(*args)
            v.badness, v.valid, v.predicted, v["time"]  # touch the result objects too
        return v

    loop(500)  # warm up allocator pools
    gc.collect()
    refs = [sys.getrefcount(a) for a in args]
    objects = len(gc.get_objects())
    rss0 = rss_bytes()
    last = loop(10_000)
    gc.collect()
    growth = rss_bytes() - rss0
    assert last.valid["time"]
    assert [sys.getrefcount(a) for a in args] == refs, "a posewatch call kept a reference to an argument"
    assert abs(len(gc.get_objects()) - objects) < 100
    assert growth < 4 * 2**20, f"RSS grew by {growth / 2**20:.1f} MiB over 10 000 evaluations"
