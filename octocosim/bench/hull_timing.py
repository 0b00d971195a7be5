"""``octocosim bench hull``: inverse convex hull time against number of points (2-D).

Points are noisy samples of a square's boundary.  Times are best of a few
runs, printed with the growth ratio to the previous size; n log n growth
means a ratio of about 10 * log(10 n) / log(n) per decade.  The target
(1e6 points in under 1 s on 2 cores) is printed, never asserted.
"""

from __future__ import annotations

import time

import numpy as np

from ..grasp.inverse_hull import inverse_convex_hull

__all__ = ["run"]


def _points(n: int, rng) -> np.ndarray:
    s = rng.uniform(0, 4, n)
    side = s.astype(int)
    t = s - side
    base = np.array([[1, -1], [1, 1], [-1, 1], [-1, -1]], float)
    step = np.array([[0, 2], [-2, 0], [0, -2], [2, 0]], float)
    pts = base[side] + step[side] * t[:, None]
    return pts + rng.normal(0, 0.02, (n, 2)) * np.abs(pts)  # some points outside, some inside


def run(quick: bool = False) -> int:
    """Print the inverse convex hull's time for 1e3 to 1e6 points; returns 0.

    Parameters
    ----------
    quick : bool
        Best of 2 runs per size instead of 5.
    """
    rng = np.random.default_rng(0)
    sizes = [10**3, 10**4, 10**5, 10**6]
    repeats = 2 if quick else 5
    prev = None
    print(f"{'points':>10} {'seconds':>10} {'ratio':>8} {'n log n ratio':>14} {'vertices':>9}")
    for n in sizes:
        pts = _points(n, rng)
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            res = inverse_convex_hull(pts)
            best = min(best, time.perf_counter() - t0)
        ratio = f"{best / prev[1]:8.1f}" if prev else f"{'-':>8}"
        expect = f"{n * np.log(n) / (prev[0] * np.log(prev[0])):14.1f}" if prev else f"{'-':>14}"
        print(f"{n:>10} {best:10.4f} {ratio} {expect} {len(res.indices):>9}")
        prev = (n, best)
    print(f"target 1e6 points < 1 s: {'met' if prev[1] < 1 else 'NOT met'} ({prev[1]:.3f} s)")
    return 0
