"""Throughput of the compiled batched simulator against work, a straightforward solve_ivp
baseline, the floating-point rate against the machine's measured peak, and peak memory.
Prints markdown tables; with --plot FILE.png draws cost against work. Not a test.

    python benchmarks/bench_performance.py [--plot docs/performance.png]
"""

from __future__ import annotations

import os
import resource
import sys
import tempfile
import time

import numpy as np
from scipy.integrate import solve_ivp

from vbident import BeamBridge, Crossing, Sensor, Vehicle
from vbident.bridge import fe

YY = dict(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0)
SDOF = {"mass": 5000.0, "stiffness": 1e6, "damping": 500.0}
SENSORS = [Sensor("d", "displacement", 12.5), Sensor("a", "acceleration", 12.5), Sensor("e", "strain", 12.5)]


def flops_per_step(m: int, nc: int, nv: int, S: int) -> int:
    """Floating-point operations of one Newmark step of one batch member (newmark_kernel):
    bridge predictors and force-free solution 14 m; vehicle predictors, C v + K u and S^-1 rhs
    4 nv^2 + 8 nv; contact terms nc (4 nv + 6 m + 6); the H matrix nc^2 (6 m + 8); the small
    solve ~ 2/3 nc^3; the updates m (2 nc + 6) + nv (2 nc + 2 nv + 4); sensors 2 S m."""
    return (14 * m + 4 * nv * nv + 8 * nv + nc * (4 * nv + 6 * m + 6) + nc * nc * (6 * m + 8)
            + (2 * nc**3) // 3 + m * (2 * nc + 6) + nv * (2 * nc + 2 * nv + 4) + 2 * S * m)


def rate(crossing: Crossing, names, values, repeat: int = 3) -> float:
    crossing.simulate(values[:1], names=names, record_states=False)          # compile / warm
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        crossing.simulate(values, names=names, record_states=False)
        best = min(best, time.perf_counter() - t0)
    return values.shape[0] / best


def sdof_values(batch: int, n_vehicles: int = 1) -> tuple[list, np.ndarray]:
    rng = np.random.default_rng(0)
    names, cols = [], []
    for v in range(n_vehicles):
        names += [(v, "mass"), (v, "stiffness"), (v, "damping")]
        cols += [rng.uniform(500, 50000, batch), rng.uniform(1e5, 1e7, batch), rng.uniform(50, 5000, batch)]
    return names, np.column_stack(cols)


def beam_crossing(modes: int, duration: float = 1.0, n_vehicles: int = 1) -> Crossing:
    bridge = BeamBridge(**YY, modes=modes, damping_ratio=0.02, bottom_fibre=0.5)
    cars = [Vehicle("sdof", SDOF, speed=25.0, x0=-4.0 * i) for i in range(n_vehicles)]
    return Crossing(bridge, cars, SENSORS, dt=1e-3, duration=duration)


def solve_ivp_baseline(modes: int, method: str, duration: float = 1.0) -> float:
    """The same physics written straightforwardly: one simulation, scipy's solve_ivp on
    [xi, xi', u, u'] with the contact force in the right-hand side; returns simulations/s."""
    b = BeamBridge(**YY, modes=modes, damping_ratio=0.02)
    w, z = 2 * np.pi * b.frequencies_hz, b.damping_ratios
    M, K, C, V = SDOF["mass"], SDOF["stiffness"], SDOF["damping"], 25.0

    def rhs(t, y):
        q, qd, u, ud = y[:modes], y[modes:2 * modes], y[-2], y[-1]
        x = np.array([V * t])
        N, dN = b.shapes_at(x)[0], b.slopes_at(x)[0]
        F = max(-K * (u - N @ q) - C * (ud - N @ qd - V * dN @ q), 0.0)
        return np.concatenate([qd, -2 * z * w * qd - w**2 * q - N * F, [ud, -9.81 + F / M]])

    y0 = np.zeros(2 * modes + 2)
    y0[-2] = -M * 9.81 / K
    t_eval = np.arange(0.0, duration + 1e-12, 1e-3)
    t0 = time.perf_counter()
    solve_ivp(rhs, (0, duration), y0, method=method, t_eval=t_eval, rtol=1e-6, atol=1e-12)
    return 1.0 / (time.perf_counter() - t0)


def peak_gflops() -> float:
    """The machine's measured peak: a large float64 matrix product (BLAS, all cores)."""
    a = np.random.default_rng(0).standard_normal((2000, 2000))
    a @ a
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        a @ a
        best = min(best, time.perf_counter() - t0)
    return 2 * 2000**3 / best / 1e9


def main() -> None:
    import numba
    plot = sys.argv[sys.argv.index("--plot") + 1] if "--plot" in sys.argv else None
    print(f"# vbident simulator performance: {os.cpu_count()} cores, numba {numba.__version__} "
          f"({numba.config.NUMBA_NUM_THREADS} threads), Newmark, dt = 1 ms, 3 sensors\n")
    points = []                                                   # (flops, seconds) for the plot

    print("## SDOF on a 50-mode beam, 1 s crossing: batch size\n")
    print("| batch | simulations/s | GFLOP/s |")
    print("|---|---|---|")
    cr = beam_crossing(50)
    f1 = flops_per_step(50, 1, 1, 3) * (cr.n_out - 1)
    for batch in (1, 10, 100, 200, 1000):
        names, vals = sdof_values(batch)
        r = rate(cr, names, vals)
        points.append((f1 * batch, batch / r))
        print(f"| {batch} | {r:,.0f} | {r * f1 / 1e9:.2f} |")
    r200_50 = rate(cr, *sdof_values(200))

    print("\n## SDOF, batch 200, 1 s crossing: modes\n")
    print("| modes | highest Hz | simulations/s | GFLOP/s |")
    print("|---|---|---|---|")
    for modes in (5, 10, 20, 50, 100):
        c = beam_crossing(modes)
        r = rate(c, *sdof_values(200))
        f = flops_per_step(modes, 1, 1, 3) * (c.n_out - 1)
        points.append((f * 200, 200 / r))
        print(f"| {modes} | {c.bridge.frequencies_hz[-1]:,.0f} | {r:,.0f} | {r * f / 1e9:.2f} |")

    print("\n## SDOF vehicles on the 50-mode beam, batch 200: vehicles and crossing length\n")
    print("| vehicles | duration (s) | steps | simulations/s | steps x simulations / s |")
    print("|---|---|---|---|---|")
    for nveh, dur in ((1, 0.5), (1, 1.0), (1, 2.0), (1, 4.0), (2, 1.0), (3, 1.0)):
        c = beam_crossing(50, dur, nveh)
        r = rate(c, *sdof_values(200, nveh))
        f = flops_per_step(50, nveh, nveh, 3) * (c.n_out - 1)
        points.append((f * 200, 200 / r))
        print(f"| {nveh} | {dur} | {c.n_out - 1} | {r:,.0f} | {r * (c.n_out - 1) / 1e6:.2f} M |")

    print("\n## The paper's full-scale truck (7 DOF, 4 wheels), 1 s at dt = 1 ms\n")
    print("| bridge | modes | batch | simulations/s | GFLOP/s |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ.setdefault("VBIDENT_CACHE_DIR", tmp)
        slab = fe.slab_bridge(fe.SlabModel())
        truck = Vehicle("two_axle_3d", {}, speed=10.0, y=2.0)
        s5 = [Sensor("S5_d", "displacement", 6.0, 4.0), Sensor("S5_a", "acceleration", 6.0, 4.0),
              Sensor("S5_e", "strain", 6.0, 4.0)]
        for name, bridge in (("beam", BeamBridge(**YY, modes=50, damping_ratio=0.02, bottom_fibre=0.5)),
                             ("slab (FE)", slab)):
            sensors = SENSORS if name == "beam" else s5
            c = Crossing(bridge, [truck], sensors, dt=1e-3, duration=1.0)
            rng = np.random.default_rng(1)
            vals = np.column_stack([rng.uniform(0.5, 2.0, 200) * truck.params["body_mass"],
                                    rng.uniform(0.5, 2.0, 200) * truck.params["k_susp_rear"]])
            r = rate(c, [(0, "body_mass"), (0, "k_susp_rear")], vals)
            f = flops_per_step(50, 4, 7, 3) * (c.n_out - 1)
            points.append((f * 200, 200 / r))
            print(f"| {name} | 50 | 200 | {r:,.0f} | {r * f / 1e9:.2f} |")

    print("\n## Baseline: the same physics with scipy.integrate.solve_ivp, one simulation at a time\n")
    print("| method | modes | simulations/s | vbident batch 200 / baseline |")
    print("|---|---|---|---|")
    for method in ("LSODA", "Radau", "RK45"):
        try:
            base = solve_ivp_baseline(50, method)
            print(f"| {method} | 50 | {base:.3f} | {r200_50 / base:,.0f}x |")
        except Exception as exc:                                 # pragma: no cover
            print(f"| {method} | 50 | failed: {exc} | |")

    peak = peak_gflops()
    achieved = r200_50 * f1 / 1e9
    print(f"\n## Against the machine\n\nmeasured peak (float64 matrix product, all cores): {peak:.1f} GFLOP/s; "
          f"the SDOF / 50 modes / batch 200 kernel: {achieved:.2f} GFLOP/s = {100 * achieved / peak:.0f} % of it "
          f"({flops_per_step(50, 1, 1, 3)} flops per step and member).")
    print(f"peak resident memory of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")

    if plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        f, s = np.array(points).T
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.loglog(f, s, "o")
        line = np.logspace(np.log10(f.min()), np.log10(f.max()), 10)
        ax.loglog(line, line / (achieved * 1e9), "--", color="0.5", label=f"{achieved:.2f} GFLOP/s")
        ax.loglog(line, line / (peak * 1e9), ":", color="C3", label=f"machine peak {peak:.0f} GFLOP/s")
        ax.set_xlabel("work per call (floating-point operations)")
        ax.set_ylabel("wall time per call (s)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(plot, dpi=110)
        print(f"\nwrote {plot}")


if __name__ == "__main__":
    main()
