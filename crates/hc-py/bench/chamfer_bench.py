"""Chamfer distance + gradients: headcraft.chamfer vs SciPy cKDTree + numpy (and a torch
brute force when torch is importable), at 10K and 100K points per cloud.

    python crates/hc-py/bench/chamfer_bench.py [--repeats 5] [--sizes 10000 100000]

Every method computes the same thing: the symmetric squared Chamfer distance (mean per
direction) between two uniform random clouds in the unit cube, and its gradient with
respect to both clouds. The table reports the median wall time over the repeats and the
ratio to headcraft's. cKDTree runs with workers=-1 (all cores), as headcraft does.
"""

import argparse
import os
import statistics
import time

import numpy as np
from scipy.spatial import cKDTree

import headcraft as hc


def scipy_chamfer(x, y):
    dx, ix = cKDTree(y).query(x, workers=-1)
    dy, iy = cKDTree(x).query(y, workers=-1)
    value = (dx**2).mean() + (dy**2).mean()
    gx = 2 * (x - y[ix]) / len(x)
    gy = 2 * (y - x[iy]) / len(y)
    np.add.at(gy, ix, -2 * (x - y[ix]) / len(x))
    np.add.at(gx, iy, -2 * (y - x[iy]) / len(y))
    return value, gx, gy


def torch_brute_chamfer(torch, x, y, chunk=4096):
    xt = torch.from_numpy(x).requires_grad_()
    yt = torch.from_numpy(y).requires_grad_()

    def nearest(a, b):
        out = []
        for s in range(0, len(a), chunk):
            out.append(torch.cdist(a[s : s + chunk], b).argmin(1))
        return torch.cat(out)

    with torch.no_grad():
        ix, iy = nearest(xt, yt), nearest(yt, xt)
    value = ((xt - yt[ix]) ** 2).sum(1).mean() + ((yt - xt[iy]) ** 2).sum(1).mean()
    value.backward()
    return value.item(), xt.grad.numpy(), yt.grad.numpy()


def median_time(f, repeats):
    f()  # warm-up (allocations, thread pools)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000])
    parser.add_argument("--torch-max", type=int, default=10_000,
                        help="largest size the torch brute force runs at (it is O(N·M))")
    args = parser.parse_args()
    try:
        import torch
    except ImportError:
        torch = None
        print("torch is not installed: the torch brute-force column is skipped")
    print(f"{os.cpu_count()} CPUs, float32 clouds, median of {args.repeats} runs")
    print(f"{'points':>8} {'method':<26} {'time (ms)':>10} {'× headcraft':>12}")
    rng = np.random.default_rng(0)
    for n in args.sizes:
        x = rng.random((n, 3), dtype=np.float32)
        y = rng.random((n, 3), dtype=np.float32)
        ours = hc.chamfer(x, y)
        ref = scipy_chamfer(x.astype(np.float64), y.astype(np.float64))
        assert abs(ours[0] - ref[0]) <= 1e-4 * ref[0], (ours[0], ref[0])
        assert np.allclose(ours[1], ref[1], rtol=1e-3, atol=1e-9)
        rows = [("headcraft.chamfer", median_time(lambda: hc.chamfer(x, y), args.repeats))]
        rows.append(("cKDTree + numpy", median_time(lambda: scipy_chamfer(x, y), args.repeats)))
        if torch is not None and n <= args.torch_max:
            rows.append(("torch brute force (cdist)",
                         median_time(lambda: torch_brute_chamfer(torch, x, y), args.repeats)))
        base = rows[0][1]
        for name, t in rows:
            print(f"{n:>8} {name:<26} {t * 1e3:>10.1f} {t / base:>12.2f}")


if __name__ == "__main__":
    main()
