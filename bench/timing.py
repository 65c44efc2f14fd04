"""Timing helper shared by the benchmarks."""
import time


def best_of(fn, repeats=3, warm=True):
    """The fastest of `repeats` runs of fn(), in seconds, after one warm-up run if asked."""
    if warm:
        fn()  # caches, thread pools
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)
