"""Register a template to synthetic scans and score the results with the Table-1 metrics.

    python crates/hc-py/examples/register_and_score.py [--scans 4] [--iterations 60] [--out DIR]

The template is a sphere of radius 10 cm (an icosphere, 642 vertices); each scan is a
bumpy sphere (its own seeded bumps, 10242 vertices, seen as a mesh). Each scan is registered with the
two-stage method (the paper's weights, fewer iterations), then the registered meshes and
the bare template are scored against the scans as sets (MMD-CD, COV-CD, 1-NNA-CD, JSD on
surface samples, in the reference set's unit-sphere frame). Exits non-zero when the
registration does not beat the bare template on MMD, or fails to fit a scan.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import headcraft as hc


def synthetic_scan(seed):
    rng = np.random.default_rng(seed)
    v, f = hc.icosphere(5)
    v = v.astype(np.float64)
    freq = rng.uniform(2, 4, 3)
    phase = rng.uniform(0, 2 * np.pi, 3)
    bump = 1.0 + 0.08 * np.prod(np.sin(freq * v + phase), axis=1) + rng.uniform(-0.03, 0.03)
    return 0.1 * v * bump[:, None], f


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=4)
    parser.add_argument("--iterations", type=int, default=100, help="Adam steps of stage 1")
    parser.add_argument("--points", type=int, default=2048, help="samples per mesh")
    parser.add_argument("--out", type=Path, help="write the registered meshes here")
    args = parser.parse_args()

    tv, tf = hc.icosphere(3)
    tv = 0.1 * tv.astype(np.float64)
    config = hc.RegistrationConfig()
    config.stage1.iterations = args.iterations
    config.stage2.iterations = max(1, args.iterations * 3 // 5)
    # The paper's stage-2 rate (3e-4) is tuned for 1000 iterations; converge in fewer.
    config.stage2.learning_rate = 3e-3

    scans, registered = [], []
    t0 = time.perf_counter()
    for i in range(args.scans):
        sv, sf = synthetic_scan(seed=i)
        out = hc.register(tv, tf, sv, scan_faces=sf, config=config)
        s1, s2 = out["stage1_losses"], out["stage2_losses"]
        before = np.sqrt(hc.closest_points(sv, sf, tv)[1]).mean() * 1e3
        after = np.sqrt(hc.closest_points(sv, sf, out["vertices"])[1]).mean() * 1e3
        print(f"scan {i}: stage 1 loss {s1[0, 0]:.4g} -> {s1[-1, 0]:.4g}, "
              f"stage 2 {s2[0, 0]:.4g} -> {s2[-1, 0]:.4g}; "
              f"template to scan {before:.2f} mm -> {after:.2f} mm")
        if not after < before:
            sys.exit(f"scan {i}: the registration did not move the template closer")
        scans.append((sv, sf))
        registered.append(out["vertices"])
        if args.out:
            args.out.mkdir(parents=True, exist_ok=True)
            hc.write_mesh(args.out / f"registered_{i}.ply", out["vertices"], tf)
    print(f"registered {args.scans} scans in {time.perf_counter() - t0:.1f} s")

    def samples(v, f, seed):
        return hc.sample_surface(v, f, args.points, seed=seed)[0]

    reference = [samples(v, f, 100 + i) for i, (v, f) in enumerate(scans)]
    methods = {
        "registered": [samples(v, tf, 200 + i) for i, v in enumerate(registered)],
        "template only": [samples(tv, tf, 300 + i) for i in range(args.scans)],
    }
    print(f"{'method':<14} {'MMD-CD':>10} {'COV-CD':>8} {'1-NNA':>8} {'JSD':>8}")
    scores = {}
    for name, clouds in methods.items():
        m = hc.distribution_metrics(clouds, reference, jsd_resolution=64)
        scores[name] = m
        print(f"{name:<14} {m['mmd']:>10.3g} {m['cov']:>8.2f} {m['nna']:>8.2f} {m['jsd']:>8.3f}")
    if not scores["registered"]["mmd"] < scores["template only"]["mmd"]:
        sys.exit("the registration did not beat the bare template on MMD-CD")


if __name__ == "__main__":
    main()
