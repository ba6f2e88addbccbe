"""Chamfer distance + gradients: headcraft (numpy and torch) against what a PyTorch / SciPy
user runs instead, at 10K and 100K points per cloud, all in one run.

    python crates/hc-py/bench/chamfer_bench.py [--repeats 5] [--sizes 10000 100000]

Every method computes the same thing on the same float32 clouds: the symmetric squared
Chamfer distance (mean per direction) and its gradient with respect to both clouds.
The clouds are drawn as the reference benchmarks draw theirs (the unit sphere plus
Gaussian noise of 0.01, seeds 1 and 2). Methods:

- ``headcraft.chamfer``: numpy in, value and both gradients out (k-d trees in Rust, the
  burn graph forward and backward).
- ``headcraft.torch.chamfer``: the same through the ``torch.autograd.Function``,
  forward + ``backward()`` on two leaf tensors.
- ``cKDTree + torch grad``: SciPy ``cKDTree`` indices for both directions, then the
  distances of the gathered neighbours forward + backward in torch (the reference
  benchmarks' ``ckdtree_plus_torch_grad``).
- ``cKDTree + numpy``: the same indices, the gradient scattered with ``np.add.at``.
- ``torch brute force (cdist)``: nearest neighbours by chunked ``torch.cdist`` + argmin
  (PyTorch3D's CPU k-NN), then the same gathered-distance autograd
  (``torch_bruteforce_cdist``).
- ``torch brute force (mm)``: the chunk scores ``‖y‖² − 2x·y`` from one matmul into a
  reused buffer, the fastest brute force in plain torch (``torch_bruteforce_mm``).

Each row is the median wall time over the repeats (after one warm-up run; none for the
seconds-long brute force), its ratio to
``headcraft.chamfer``, and the share of the CPUs other processes used during the timed
runs (median; the machine may be shared). torch runs with one thread per CPU, cKDTree
with ``workers=-1``, headcraft's rayon pool on every core. Without torch the torch rows
are skipped. The output is a Markdown table headed by its command, machine and date.
"""

import argparse
import datetime
import os
import platform
import statistics
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

import headcraft as hc

_HZ = os.sysconf("SC_CLK_TCK")
_NCPU = os.cpu_count() or 1


def sphere_cloud(n, noise, seed):
    """n points on the unit sphere plus Gaussian noise (float32), as the reference
    benchmarks draw them."""
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    p += noise * rng.normal(size=(n, 3))
    return np.ascontiguousarray(p, dtype=np.float32)


def scipy_indices(x, y):
    _, ix = cKDTree(y).query(x, workers=-1)
    _, iy = cKDTree(x).query(y, workers=-1)
    return ix, iy


def scipy_numpy_chamfer(x, y):
    ix, iy = scipy_indices(x, y)
    rx, ry = x - y[ix], y - x[iy]
    value = (rx**2).sum(1).mean() + (ry**2).sum(1).mean()
    gx = 2 * rx / len(x)
    gy = 2 * ry / len(y)
    np.add.at(gy, ix, -2 * rx / len(x))
    np.add.at(gx, iy, -2 * ry / len(y))
    return float(value), gx, gy


def gathered_chamfer(torch, x, y, ix, iy):
    """Value and both gradients of the Chamfer distance for fixed neighbour indices."""
    xt = torch.from_numpy(x).requires_grad_()
    yt = torch.from_numpy(y).requires_grad_()
    value = ((xt - yt[ix]) ** 2).sum(1).mean() + ((yt - xt[iy]) ** 2).sum(1).mean()
    value.backward()
    return value.item(), xt.grad.numpy(), yt.grad.numpy()


def ckdtree_torch_chamfer(torch, x, y):
    ix, iy = scipy_indices(x, y)
    return gathered_chamfer(torch, x, y, torch.from_numpy(ix), torch.from_numpy(iy))


def brute_indices(torch, a, b, chunk, impl):
    """Index of the nearest row of b for every row of a, by brute force over chunks of a."""
    a, b = torch.from_numpy(a), torch.from_numpy(b)
    idx = torch.empty(len(a), dtype=torch.long)
    with torch.no_grad():
        if impl == "cdist":
            for s in range(0, len(a), chunk):
                idx[s : s + chunk] = torch.cdist(a[s : s + chunk], b).argmin(1)
        else:
            bb = torch.cat([-2.0 * b.t(), (b * b).sum(1)[None]]).contiguous()  # (4, M)
            aa = torch.cat([a, torch.ones(len(a), 1, dtype=a.dtype)], 1).contiguous()
            buf = torch.empty(min(chunk, len(a)), len(b), dtype=a.dtype)
            for s in range(0, len(a), chunk):
                rows = aa[s : s + chunk]
                out = buf[: len(rows)]
                torch.mm(rows, bb, out=out)
                idx[s : s + chunk] = out.argmin(1)
    return idx


def brute_torch_chamfer(torch, x, y, chunk, impl):
    ix = brute_indices(torch, x, y, chunk, impl)
    iy = brute_indices(torch, y, x, chunk, impl)
    return gathered_chamfer(torch, x, y, ix, iy)


def headcraft_torch_chamfer(torch, x, y):
    from headcraft.torch import chamfer

    xt = torch.from_numpy(x).requires_grad_()
    yt = torch.from_numpy(y).requires_grad_()
    value = chamfer(xt, yt)
    value.backward()
    return value.item(), xt.grad.numpy(), yt.grad.numpy()


def _busy_jiffies():
    with open("/proc/stat") as f:
        v = [int(t) for t in f.readline().split()[1:8]]
    user, nice, system, _idle, _iowait, irq, softirq = v
    return user + nice + system + irq + softirq


def _own_cpu_s():
    t = os.times()
    return t.user + t.system


def wait_quiet(max_wait_s, window_s=2.0, threshold=0.05):
    """Wait up to max_wait_s for a window in which other processes use < threshold of the
    CPUs (a shared machine's builds come and go)."""
    start = time.perf_counter()
    while time.perf_counter() - start < max_wait_s:
        b0, o0 = _busy_jiffies(), _own_cpu_s()
        time.sleep(window_s)
        other = (_busy_jiffies() - b0) / _HZ - (_own_cpu_s() - o0)
        if other / (window_s * _NCPU) < threshold:
            return


def timed(f, repeats, warmup, quiet_wait):
    """(median seconds, median share of the CPUs used by other processes, last result)."""
    result = None
    for _ in range(warmup):
        result = f()
    times, foreign = [], []
    for _ in range(repeats):
        wait_quiet(quiet_wait)
        b0, o0, t0 = _busy_jiffies(), _own_cpu_s(), time.perf_counter()
        result = f()
        wall = time.perf_counter() - t0
        other = (_busy_jiffies() - b0) / _HZ - (_own_cpu_s() - o0)
        times.append(wall)
        foreign.append(min(max(other / (wall * _NCPU), 0.0), 1.0))
    return statistics.median(times), statistics.median(foreign), result


def check_agrees(name, result, reference, grads):
    value, gx, gy = result
    rv, rgx, rgy = reference
    if abs(value - rv) > 1e-4 * abs(rv):
        sys.exit(f"{name}: value {value} differs from headcraft's {rv}")
    if grads:
        for g, rg, side in ((gx, rgx, "x"), (gy, rgy, "y")):
            # float32 searches may pick another neighbour at a near-tie: allow a few rows.
            bad = ~np.isclose(g, rg, rtol=1e-3, atol=1e-3 * np.abs(rg).max()).all(1)
            if bad.mean() > 1e-3:
                sys.exit(f"{name}: gradient w.r.t. {side} differs on {bad.sum()} rows")


def runs(n):
    return f"{n} run" if n == 1 else f"{n} runs"


def machine_line():
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    load = ", load average %.1f" % os.getloadavg()[0] if hasattr(os, "getloadavg") else ""
    return f"{_NCPU} × {cpu}{load}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--brute-repeats", type=int, default=3,
                        help="repeats of the brute-force rows (O(N·M): 20 s a run at 100K)")
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000])
    parser.add_argument("--brute-max", type=int, default=100_000,
                        help="largest size the torch brute force runs at")
    parser.add_argument("--brute-impls", nargs="*", choices=["cdist", "mm"],
                        default=["cdist", "mm"], help="which torch brute forces to run")
    parser.add_argument("--chunk", type=int, default=1024, help="rows per brute-force chunk")
    parser.add_argument("--quiet-wait", type=float, default=0.0,
                        help="before each timed run wait up to this many seconds for the "
                             "other processes to leave the CPUs (< 5%% busy for 2 s)")
    args = parser.parse_args()
    try:
        import torch
    except ImportError:
        torch = None
    versions = f"numpy {np.__version__}, SciPy {__import__('scipy').__version__}"
    if torch is not None:
        torch.set_num_threads(_NCPU)
        versions += f", PyTorch {torch.__version__} ({torch.get_num_threads()} threads)"
    command = "python " + " ".join([os.path.relpath(__file__)] + sys.argv[1:])
    date = datetime.date.today().isoformat()
    print(f"`{command}` on {machine_line()}; {versions}; {date}. Float32 clouds, value and "
          f"both gradients; median of {runs(args.repeats)} after a warm-up "
          f"({runs(args.brute_repeats)}, no warm-up, for brute force).")
    if torch is None:
        print("\ntorch is not installed: the torch rows are skipped.")
    print()
    print("| points | method | median | × headcraft.chamfer | other processes' CPU |")
    print("| ---: | --- | ---: | ---: | ---: |")
    for n in args.sizes:
        x = sphere_cloud(n, 0.01, seed=1)
        y = sphere_cloud(n, 0.01, seed=2)
        # (name, function, repeats, warm-ups, whether its gradients are compared)
        methods = [("headcraft.chamfer", lambda: hc.chamfer(x, y), args.repeats, 1, True)]
        if torch is not None:
            methods.append(("headcraft.torch.chamfer",
                            lambda: headcraft_torch_chamfer(torch, x, y), args.repeats, 1, True))
            methods.append(("cKDTree + torch grad",
                            lambda: ckdtree_torch_chamfer(torch, x, y), args.repeats, 1, True))
        methods.append(("cKDTree + numpy", lambda: scipy_numpy_chamfer(x, y), args.repeats, 1, True))
        if torch is not None and n <= args.brute_max:
            for impl in args.brute_impls:
                methods.append((f"torch brute force ({impl})",
                                lambda impl=impl: brute_torch_chamfer(torch, x, y, args.chunk, impl),
                                args.brute_repeats, 0, False))
        base = reference = None
        for name, f, repeats, warmup, grads in methods:
            t, busy, result = timed(f, repeats, warmup, args.quiet_wait)
            if base is None:
                base, reference = t, result
            else:
                check_agrees(name, result, reference, grads)
            ms = f"{t * 1e3:.1f} ms" if t < 10 else f"{t:.2f} s"
            print(f"| {n:,} | {name} | {ms} | {t / base:.2f} | {busy:.0%} |", flush=True)


if __name__ == "__main__":
    main()
