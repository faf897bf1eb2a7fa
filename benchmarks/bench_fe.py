"""Time and memory of the finite-element bridge builds (prints a table; not a test).

Cold = a fresh build in OpenSees (its own interpreter); cached = read back from the disk cache.
Memory = peak resident set of the OpenSees build process.

    python benchmarks/bench_fe.py
"""

from __future__ import annotations

import os
import resource
import tempfile
import time

from vbident.bridge import fe


def measure(label: str, build, model) -> None:
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    bridge = build(model)
    cold = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    build(model)
    cached = time.perf_counter() - t0
    mem = f"{peak / 1024:.0f} MiB" if peak > before else "(below an earlier build's peak)"
    print(f"| {label} | {bridge.x.size} | {bridge.n_modes} | {bridge.frequencies_hz[-1]:.0f} | {cold:.2f} | "
          f"{cached * 1e3:.0f} ms | {mem} |")


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["VBIDENT_CACHE_DIR"] = tmp
        print("| bridge | deck nodes | modes | highest Hz | cold build (s) | cached | peak memory of the build |")
        print("|---|---|---|---|---|---|---|")
        measure("slab 48 x 32, 50 modes (default)", fe.slab_bridge, fe.SlabModel())
        measure("slab 24 x 16, 50 modes", fe.slab_bridge, fe.SlabModel(mesh=(24, 16)))
        measure("slab 96 x 64, 50 modes", fe.slab_bridge, fe.SlabModel(mesh=(96, 64)))
        measure("girder 20 x 2, 30 modes (default)", fe.girder_bridge, fe.GirderModel())
        measure("girder 40 x 4, 50 modes", fe.girder_bridge, fe.GirderModel(mesh=(40, 4), modes=50))


if __name__ == "__main__":
    main()
