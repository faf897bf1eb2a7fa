"""Accuracy of vbident's integrators against the independent reference solver (prints a table;
not a test).

For each case, the normalised RMS error ``||sim - ref||_2 / ||ref||_2`` over the record of every
sensor channel (displacement, acceleration, strain), and the worst contact force and vehicle DOF
displacement, at dt = 1 ms, for each integrator in ``vbident.simulate.INTEGRATORS``. The
reference is tests/reference_vbi.py (DOP853 at rtol 1e-10, restarted at every wheel entry/exit
and lift-off/landing; its own error is below 1e-4 on these records).

Cases: the issue's three (Yang & Yau beam, SDOF, 8 modes; the paper's 12 m slab as a beam, SDOF,
5 modes; a half car on a 30 m beam, 1 % damping, 12 modes), the same with 20 and 50 modes, and
the cases of tests/test_reference_solver.py (tests/vbi_cases.py). The 50-mode beams reach 9 to
23 kHz, where the reference needs 30-80 s each; ``--quick`` leaves them out.

    python benchmarks/bench_accuracy.py [--integrator NAME ...] [--substeps N] [--case TEXT ...] [--quick]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))     # the repository's tests package

from tests import reference_vbi as rv  # noqa: E402
from tests import vbi_cases as vc  # noqa: E402
from vbident.simulate import INTEGRATORS  # noqa: E402


def cases(quick: bool):
    out = list(vc.ISSUE_CASES)
    for modes in (20,) if quick else (20, 50):
        out += [c.with_modes(modes) for c in vc.ISSUE_CASES]
    return out + list(vc.TEST_CASES)


def errors(case, ref, integrator, substeps):
    t0 = time.perf_counter()
    sim = case.crossing(integrator=integrator, substeps=substeps).simulate()
    seconds = time.perf_counter() - t0
    rows = {name: rv.nrms(sim.response(name), ref.response(name)) for name in ref.names}
    rows["max contact force"] = max(rv.nrms(sim.contact_forces[0, j], ref.contact_forces[j])
                                    for j in range(ref.contact_forces.shape[0]))
    rows["max vehicle DOF"] = max(rv.nrms(sim.vehicle_displacements[0, j], ref.vehicle_displacements[j])
                                  for j in range(ref.vehicle_displacements.shape[0]))
    return rows, seconds, sim.substeps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--integrator", action="append", choices=INTEGRATORS,
                    help="integrator(s) to compare (default: every one of vbident.simulate.INTEGRATORS)")
    ap.add_argument("--substeps", type=int, default=None, help="internal steps per 1 ms output step (default: the integrator's)")
    ap.add_argument("--case", action="append", help="only cases whose name contains this text")
    ap.add_argument("--quick", action="store_true", help="leave out the 50-mode versions of the issue's cases")
    args = ap.parse_args()
    integrators = args.integrator or list(INTEGRATORS)
    print(f"# normalised RMS error (%) against the reference, dt = 1 ms, substeps = {args.substeps or 'default'}")
    for case in cases(args.quick):
        if args.case and not any(s in case.name for s in args.case):
            continue
        bridge = case.reference_bridge()
        ref = case.reference()
        print(f"\n## {case.name}: {bridge.n_modes} modes (top {bridge.frequencies_hz.max():.0f} Hz), "
              f"{ref.time[-1]:.2f} s, {len(ref.events)} lift-off/landing events; reference {ref.seconds:.1f} s "
              f"({ref.nfev} evaluations). {case.note}")
        results = {i: errors(case, ref, i, args.substeps) for i in integrators}
        width = max(len(n) for n in results[integrators[0]][0])
        print(f"| {'channel':{width}s} | " + " | ".join(f"{i:>9s}" for i in integrators) + " |")
        print(f"|{'-' * (width + 2)}|" + "|".join("-" * 11 for _ in integrators) + "|")
        for name in results[integrators[0]][0]:
            print(f"| {name:{width}s} | " + " | ".join(f"{100 * results[i][0][name]:9.4f}" for i in integrators) + " |")
        print(f"| {'run time (s), substeps':{width}s} | "
              + " | ".join(f"{results[i][1]:5.2f}, {results[i][2]:>2d}" for i in integrators) + " |")


if __name__ == "__main__":
    main()
