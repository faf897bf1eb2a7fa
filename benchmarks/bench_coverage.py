"""Coverage of the 95 % intervals (prints a table; not a test).

The paper's SDOF case (Table 10: M = 5000 kg, K = 1e6 N/m, C = 500 N s/m at 10 m/s, class B road,
station at midspan) at 5 % noise, over many noise seeds. The data are not vbident's own: they
come from the independent DOP853 solver tests/reference_vbi.py (the paper's slab as a 10-mode
beam, tests/test_identify_independent.py's ``paper_10_modes_class_b`` case), with white noise of
5 % of each channel's RMS added (vbident.add_noise, seed = the row's seed). vbident identifies
with the documented defaults (``Settings()``), then

* the Jacobian interval: value +- 1.96 std (linearised, what ``identify`` reports without
  ``--posterior``);
* the posterior interval: 2.5-97.5 percentiles of the emcee posterior (``PosteriorSettings()``,
  seed = the row's seed).

For each response and parameter it prints the fraction of seeds whose interval holds the true
value (targets: M and K >= 90 %, C >= 85 %), the mean interval width relative to the true value,
and the posterior's time, acceptance fraction, autocorrelation time and effective samples per
second.

    python benchmarks/bench_coverage.py [--seeds 20] [--responses displacement acceleration strain]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))     # the repository's tests package

from tests import test_identify_independent as ti  # noqa: E402
from vbident import add_noise  # noqa: E402
from vbident.identify import PosteriorSettings, Settings, identify  # noqa: E402

NAMES = ("mass", "stiffness", "damping")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--noise", type=float, default=0.05)
    ap.add_argument("--responses", nargs="+", default=["displacement", "acceleration", "strain"],
                    choices=list(ti.CHANNELS))
    ap.add_argument("--steps", type=int, default=PosteriorSettings().steps)
    args = ap.parse_args(argv)
    crossing, clean = ti.sdof_case("paper_10_modes_class_b")
    print(f"# coverage of the 95 % intervals: paper's SDOF, {100 * args.noise:g} % noise, {args.seeds} seeds, "
          f"independent reference data, posterior {args.steps} steps")
    for response in args.responses:
        k = ti.CHANNELS.index(response)
        inside = {"jacobian": np.zeros((args.seeds, 3), bool), "posterior": np.zeros((args.seeds, 3), bool)}
        width = {"jacobian": np.zeros((args.seeds, 3)), "posterior": np.zeros((args.seeds, 3))}
        stats = []
        for s in range(args.seeds):
            measured = add_noise(clean[[k]], args.noise, seed=s + 1)
            t0 = time.perf_counter()
            res = identify(crossing, ti.paper_parameters(ti.SDOF, ti.SDOF), [response], measured, Settings(seed=s + 1),
                           posterior=PosteriorSettings(steps=args.steps, seed=s + 1))
            total = time.perf_counter() - t0
            post = res.posterior
            for j, p in enumerate(res.parameters):
                jac = (p.value - 1.96 * p.std, p.value + 1.96 * p.std)
                for kind, (lo, hi) in (("jacobian", jac), ("posterior", p.interval95)):
                    inside[kind][s, j] = lo <= p.true <= hi
                    width[kind][s, j] = (hi - lo) / p.true
            stats.append((total, post.elapsed_s, post.acceptance_fraction, float(np.max(post.autocorrelation_time)),
                          post.effective_samples, post.effective_samples_per_s, post.converged, post.multimodal))
            print(f"  {response} seed {s + 1}: " + " ".join(
                f"{n}={p.value:.5g} [{p.interval95[0]:.5g}, {p.interval95[1]:.5g}] J+-{1.96 * p.std:.3g}"
                for n, p in zip(NAMES, res.parameters)) + f"  ({total:.1f} s)", flush=True)
        st = np.array(stats, dtype=float)
        print(f"\n## {response}: coverage of the true value over {args.seeds} seeds\n")
        print("| interval | M | K | C | width M | width K | width C |")
        print("|---|---|---|---|---|---|---|")
        for kind in ("jacobian", "posterior"):
            cov = inside[kind].mean(axis=0)
            w = width[kind].mean(axis=0)
            print(f"| {kind} | " + " | ".join(f"{100 * c:.0f} %" for c in cov) + " | "
                  + " | ".join(f"{100 * x:.3g} %" for x in w) + " |")
        print(f"\nposterior: {st[:, 1].mean():.1f} s per identification (fit + posterior {st[:, 0].mean():.1f} s), "
              f"acceptance {st[:, 2].mean():.2f}, max tau {st[:, 3].mean():.1f} steps, "
              f"{st[:, 4].mean():.0f} effective samples ({st[:, 5].mean():.0f} per s), "
              f"converged {int(st[:, 6].sum())}/{args.seeds}, multimodal {int(st[:, 7].sum())}/{args.seeds}\n",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
