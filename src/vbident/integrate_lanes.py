"""The exact kernel with the batch in SIMD lanes: the hot path of identification.

:func:`vbident.integrate.exact_kernel` runs one batch member at a time, its inner loops over the
modes of that member. Each step of one member is a chain of dependent small operations (modal
sums, tyre law, a division or a 4 x 4 solve, the modal update that feeds the next step's sums),
so a core spends most of a step waiting on latencies, and 10 dynamic modes fill two and a half
AVX2 registers. Here ``LANES`` members that ride the same geometry advance together: every state
array has the members in its last, contiguous axis, every innermost loop runs over them, so each
operation of the step is one vector instruction over the lanes and the lanes' chains are
independent. The arithmetic is the same as the per-member kernel's, term by term (the wheels'
modal sums for the next step are fused into the modal update for every wheel, not only the
first): the results agree to round-off (tests/test_kernel_lanes.py, tests/test_kernel_reference.py).

Used by :func:`vbident.integrate.exact_kernel` when its arguments allow (:func:`applies`): the
condensation's products precomputed per geometry (``pre``: several members per geometry, the
identification batch), a size pair of :data:`LANE_SIZES` (of :data:`vbident.integrate.FIXED_SIZES`)
and at most :data:`LANE_MODES` modes in the time loop; other calls run the per-member kernel.
Members are grouped by geometry and each group cut into chunks of :func:`lane_count`'s width;
a chunk's spare lanes repeat its last member (computed, written again with the same values).
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

from vbident import integrate
from vbident.integrate import _contact_forces_outlined, _sensor_force_rows, _sensor_state_rows, _step_rows

LANES = 128
"""The most batch members per chunk (the lanes of the kernel's vector loops); 0 turns the lanes
kernel off (every call then runs the per-member kernel). :func:`lane_count` chooses the count of
a call. docs/performance.md has the measured alternatives."""

LANE_SIZES = frozenset({(1, 1)})
"""The (vehicle DOFs, wheels) pairs that run in lanes: the SDOF. The paper's truck (7, 4) runs
the per-member kernel: in lanes it was not reliably faster (batches of 200, 2 threads, six
alternating runs, lanes / per member: 52.9 / 42.8, 39.1 / 48.6, 37.6 / 45.3, 44.4 / 35.8, 52.0 /
42.5 and 47.1 / 45.2 ms; docs/performance.md). Each lane carries its own 14 x 14 vehicle
propagator, and a chunk's worth of them no longer fits the core's first-level cache, while one
member's does. The kernel is correct for any size (tested with the half car's) and kept general
for other sizes and machines."""

_KERNELS: dict = {}


LANE_MODES = 32
"""The most modes in the time loop (the dynamic ones, with the quasi-static split) with which a
call runs in lanes: a chunk's modal state is 5 x modes x lanes numbers, and beyond about this
it no longer stays in the first-level cache. Measured (the SDOF on the benchmark's beam, every
mode in the loop, alternating; per member / lanes, ms per call): 10 modes 3.5 / 3.1 (batch 40)
and 13.5 / 9.5 (batch 200); 20 modes 4.9 / 4.0 and 17.3 / 11.7; 30 modes 6.0 / 4.6 and 20.5 /
12.9; 50 modes 4.7 / 6.0 and 18.7 / 17.2 (the demo's slab runs 50: per member)."""


def applies(pre: bool, nv_fixed: int, nc_fixed: int, modes: int = 0) -> bool:
    """Whether :func:`run` takes this call of the exact kernel (see the module's docstring);
    ``modes``: those in the time loop (0: not known yet, as for :func:`vbident.integrate.precomputes`)."""
    return (bool(LANES) and bool(pre) and (int(nv_fixed), int(nc_fixed)) in LANE_SIZES
            and int(modes) <= LANE_MODES)


VECTOR = 32
"""Lane counts from 8 up are rounded up to a multiple of this: the lanes kernel's vector loops,
as LLVM compiles them on the development machine (AVX-512: 8 float64 per register, 4
interleaved), run their vector body on 32 lanes at a time and the rest one lane at a time. So a
chunk of 20 lanes ran scalar, 2.2 times slower per call than the per-member kernel on the demo's
batches of 40 members (0.95 against 0.43 s over 80 calls); 32 lanes, 12 of them spare, are
faster. Below 8 lanes (a Jacobian's handful of members) the scalar loops are cheaper than the
spare lanes."""


def lane_count(batch: int, threads: int, most: int = 0) -> int:
    """The lanes per chunk for a batch: as few chunks as ``most`` lanes allow, a multiple of the
    threads (none idles at the end), the members spread evenly over them, and the count rounded
    up to a multiple of :data:`VECTOR` once it reaches 8.

    >>> lane_count(200, 2, 128), lane_count(200, 2, 32), lane_count(40, 2, 128), lane_count(4, 2, 128)
    (128, 32, 32, 2)
    """
    most = most or LANES
    n_chunks = threads * -(-batch // (threads * most))
    lanes = -(-batch // n_chunks)
    return -(-lanes // VECTOR) * VECTOR if lanes >= 8 else lanes


def chunks(gidx: np.ndarray, lanes: int) -> np.ndarray:
    """The members of each chunk (n_chunks, lanes): members of one geometry, in order, ``lanes``
    at a time; a short last chunk of a geometry is filled with its last member.

    >>> chunks(np.array([0, 1, 0, 0, 1]), 2).tolist(), chunks(np.zeros(5, int), 2).tolist()
    ([[0, 2], [3, 3], [1, 4]], [[0, 1], [2, 3], [4, 4]])
    """
    if gidx.size and np.all(gidx == gidx[0]):          # the usual batch: one geometry
        return np.minimum(np.arange(-(-gidx.size // lanes) * lanes), gidx.size - 1).reshape(-1, lanes)
    groups = [np.flatnonzero(gidx == g) for g in np.unique(gidx)]
    rows = []
    for members in groups:
        for start in range(0, members.size, lanes):
            row = members[start:start + lanes]
            rows.append(np.concatenate([row, np.full(lanes - row.size, row[-1])]))
    return np.array(rows, dtype=np.int64).reshape(-1, lanes)


def run(bridge, geometry, vehicles, state0, sensors, control, products, quasi, nv_fixed, nc_fixed, outputs):
    """The exact kernel's call in lanes (arguments as :func:`vbident.integrate.exact_kernel`'s,
    ``products`` = (pre, E1, E2, E3) and ``quasi`` as it passes them to its compiled version)."""
    dampers = bool(np.any(vehicles[15] != 0.0))
    gidx = geometry[5]
    mem = chunks(gidx, lane_count(gidx.size, numba.get_num_threads()))
    kernel = lanes_version(nv_fixed, nc_fixed)
    with integrate.compiling(kernel.dispatcher, "exact"):
        kernel(mem.shape[0], bridge, geometry, vehicles, state0, sensors, control, (dampers,) + tuple(products[1:]),
               quasi, mem, outputs)


def lanes_version(nv_fixed: int, nc_fixed: int):
    """The compiled lanes kernel for these sizes, made on first use (as
    :func:`vbident.integrate.exact_version`)."""
    key = (int(nv_fixed), int(nc_fixed))
    if key not in _KERNELS:
        _KERNELS[key] = _lanes_kernel_with(*key)
    return _KERNELS[key]


def _lanes_kernel_with(nv: int, nc: int):
    """The lanes kernel compiled with the sizes as constants. Every loop over the lanes is
    innermost and free of reductions, so that it compiles to vector instructions; the lane count
    is a run-time value (``mem``'s columns), on purpose: a constant one lets LLVM unroll those
    loops in full before its loop vectoriser sees them, and the straight-line code left is not
    vectorised (the arrays may alias), which measured 3 times slower. Parallel over the chunks
    lo..hi-1: as a serial function on Python threads (:data:`vbident.integrate.SERIAL_SIZES`) it
    compiled in about 15 s instead of 47 s but did not gain from a second thread (11.3 against
    7.9 ms per call of 200 members on two threads, alternating in one process)."""

    @njit(cache=True, parallel=True, fastmath={"reassoc", "contract", "arcp"})
    def kernel(lo, hi, bridge, geometry, vehicles, state0, sensors, control, products, quasi, mem, outputs):
        omega, zeta, cb = bridge
        Nc, dNc, Vc, rc, rdc, gidx, ev_step, ev_kx, ev_kv, axd = geometry
        Phi, G0, G1, W, PW, Gg, Zu, Zv, Minv, C, K, g, pl, A, kt, ct = vehicles[:16]
        xi0, xid0, u0, v0, F0init = state0
        Ps, is_acc = sensors
        out_every, n_int, accelerating, record_states = control
        dampers, E1, E2, E3 = products
        split, Yq, TW, TS, Xq, amp0 = quasi
        resp, forces, ustore, astore = outputs
        L = mem.shape[1]
        m = omega.shape[0]
        S = Ps.shape[0]
        n2 = 2 * nv
        n_ev = 5 * nc
        a11, a12, a21, a22, b0, b1, d0e, d1, e, eh = _step_rows(cb)
        Sq, Sqd, Sp = _sensor_state_rows(Ps, is_acc, omega, zeta, e)
        Y = _sensor_force_rows(Sp, Nc, Yq, split, out_every, resp.shape[2])
        for ch in prange(lo, hi):
            gi = gidx[mem[ch, 0]]
            # the members' matrices, lane-major
            Phil = np.empty((n2, n2, L))
            PWl = np.empty((n2, nc, L))
            Wl = np.empty((n2, nc, L))
            Ggl = np.empty((n2, L))
            G0l = np.empty((n2, nv, L))
            G1l = np.empty((n2, nv, L))
            Zul = np.empty((nc, nc, L))
            Zvl = np.empty((nc, nc, L))
            Al = np.empty((nc, nv, L))
            ktl = np.empty((nc, L))
            ctl = np.empty((nc, L))
            Minvl = np.empty((nv, nv, L))
            Cl = np.empty((nv, nv, L))
            Kl = np.empty((nv, nv, L))
            gl = np.empty((nv, L))
            pll = np.empty((nv, L))
            # the state, lane-major
            q = np.empty((m, L))
            qd = np.empty((m, L))
            p = np.empty((m, L))
            xs = np.empty((m, L))
            vs = np.empty((m, L))
            z = np.empty((n2, L))
            zs = np.empty((n2, L))
            F = np.empty((nc, L))
            f0 = np.empty((nc, L))
            s0 = np.zeros((nc, L))                      # the wheels' modal sums N xi*, N xi'*, N' xi*
            s1 = np.zeros((nc, L))                      # at the next step (s1, s2: dampers only)
            s2 = np.zeros((nc, L))
            wq = np.zeros((3, nc, L))                   # their quasi-static part (split)
            work = np.empty((nc, nc, L))
            rhs = np.empty((nc, L))
            fn = np.empty((nv, L))
            f1 = np.empty((nv, L))
            tmp = np.empty((nv, L))
            acc = np.empty(L)
            rq = np.zeros((S, L))
            amp = np.zeros((n_ev, L))                   # split: the free responses' amplitudes
            act = np.empty(n_ev, dtype=np.int64)        # and the events with one, in act[:nact]
            nact = 0
            # one lane's scratch for the active-set fallback
            Hs = np.empty((nc, nc))
            f0s = np.empty(nc)
            Fs = np.empty(nc)
            works = np.empty((nc, nc))
            piv = np.empty(nc)
            active = np.ones(nc, dtype=np.bool_)
            idx = np.empty(nc, dtype=np.int64)
            for l in range(L):
                b = mem[ch, l]
                for r in range(n2):
                    Ggl[r, l] = Gg[b, r]
                    for c in range(n2):
                        Phil[r, c, l] = Phi[b, r, c]
                    for j in range(nc):
                        PWl[r, j, l] = PW[b, r, j]
                        Wl[r, j, l] = W[b, r, j]
                    for c in range(nv):
                        G0l[r, c, l] = G0[b, r, c]
                        G1l[r, c, l] = G1[b, r, c]
                for j in range(nc):
                    ktl[j, l] = kt[b, j]
                    ctl[j, l] = ct[b, j]
                    F[j, l] = F0init[b, j]
                    for c in range(nc):
                        Zul[j, c, l] = Zu[b, j, c]
                        Zvl[j, c, l] = Zv[b, j, c]
                    for r in range(nv):
                        Al[j, r, l] = A[b, j, r]
                for r in range(nv):
                    gl[r, l] = g[b, r]
                    pll[r, l] = pl[b, r]
                    z[r, l] = u0[b, r]
                    z[nv + r, l] = v0[b, r]
                    for c in range(nv):
                        Minvl[r, c, l] = Minv[b, r, c]
                        Cl[r, c, l] = C[b, r, c]
                        Kl[r, c, l] = K[b, r, c]
                for i in range(m):
                    q[i, l] = xi0[b, i]
                    qd[i, l] = xid0[b, i]
            if split:
                for ev in range(3 * nc):
                    nonzero = False
                    for l in range(L):
                        amp[2 * nc + ev, l] = amp0[mem[ch, l], ev]
                        if amp0[mem[ch, l], ev] != 0.0:
                            nonzero = True
                    if nonzero:
                        act[nact] = 2 * nc + ev
                        nact += 1
            kinks = np.zeros(n_int + 1, dtype=np.bool_)
            for j in range(nc):
                for w_ in range(2):
                    if ev_step[gi, j, w_] >= 0:
                        kinks[ev_step[gi, j, w_]] = True
            # z*_{-1} = z_0 - W F_0; p_0 = -N_0^T F_0
            for r in range(n2):
                for l in range(L):
                    zs[r, l] = z[r, l]
                for j in range(nc):
                    for l in range(L):
                        zs[r, l] -= Wl[r, j, l] * F[j, l]
            for i in range(m):
                for l in range(L):
                    p[i, l] = 0.0
                for j in range(nc):
                    nj = Nc[gi, 0, j, i]
                    for l in range(L):
                        p[i, l] -= nj * F[j, l]
            countdown = 0
            o = 0
            for n in range(n_int + 1):
                if countdown == 0:
                    countdown = out_every
                    if split:                           # the quasi-static modes' free vibrations
                        for s in range(S):
                            for l in range(L):
                                rq[s, l] = 0.0
                        for a_i in range(nact):
                            ev = act[a_i]
                            for s in range(S):
                                t_ = TS[gi, o, ev, s]
                                for l in range(L):
                                    rq[s, l] += amp[ev, l] * t_
                    for s in range(S):
                        for l in range(L):
                            a_ = rq[s, l]
                            for j in range(nc):
                                a_ -= Y[gi, o, s, j] * F[j, l]
                            acc[l] = a_
                        if is_acc[s]:
                            for i in range(m):
                                sq = Sq[s, i]
                                sqd = Sqd[s, i]
                                for l in range(L):
                                    acc[l] += sq * q[i, l] + sqd * qd[i, l]
                        else:
                            for i in range(m):
                                sq = Sq[s, i]
                                for l in range(L):
                                    acc[l] += sq * q[i, l]
                        for l in range(L):
                            resp[mem[ch, l], s, o] = acc[l]
                    for l in range(L):
                        for j in range(nc):
                            forces[mem[ch, l], j, o] = F[j, l]
                    if record_states:
                        for r in range(n2):             # z_n = z*_{n-1} + W F_n
                            for l in range(L):
                                a_ = zs[r, l]
                                for j in range(nc):
                                    a_ += Wl[r, j, l] * F[j, l]
                                z[r, l] = a_
                        for r in range(nv):             # M u'' = g + pl a_x + A^T F - C u' - K u
                            ax = axd[gi, n, r]
                            for l in range(L):
                                a_ = gl[r, l] + pll[r, l] * ax
                                for j in range(nc):
                                    a_ += Al[j, r, l] * F[j, l]
                                for c in range(nv):
                                    a_ -= Cl[r, c, l] * z[nv + c, l] + Kl[r, c, l] * z[c, l]
                                tmp[r, l] = a_
                        for r in range(nv):
                            for l in range(L):
                                a_ = 0.0
                                for c in range(nv):
                                    a_ += Minvl[r, c, l] * tmp[c, l]
                                ustore[mem[ch, l], r, o] = z[r, l]
                                astore[mem[ch, l], r, o] = a_
                    o += 1
                countdown -= 1
                if n == n_int:
                    break
                k = n + 1
                # ---- the bridge's force-free state xi*, xi'* (from the previous step's update) and,
                # at a wheel's entry or exit inside this step, its correction; then the sums again
                if n == 0 or kinks[n]:
                    if n == 0:
                        for i in range(m):
                            for l in range(L):
                                xs[i, l] = a11[i] * q[i, l] + a12[i] * qd[i, l] + b0[i] * p[i, l]
                                vs[i, l] = a21[i] * q[i, l] + a22[i] * qd[i, l] + d0e[i] * p[i, l]
                    for j in range(nc):
                        for w_ in range(2):
                            if ev_step[gi, j, w_] == n:
                                for i in range(m):
                                    kx = ev_kx[gi, j, w_, i]
                                    kv = ev_kv[gi, j, w_, i]
                                    for l in range(L):
                                        xs[i, l] += kx * F[j, l]
                                        vs[i, l] += kv * F[j, l]
                                if split:
                                    nonzero = False
                                    for l in range(L):
                                        amp[2 * j + w_, l] = F[j, l]
                                        if F[j, l] != 0.0:
                                            nonzero = True
                                    if nonzero:
                                        act[nact] = 2 * j + w_
                                        nact += 1
                    for j in range(nc):
                        for l in range(L):
                            s0[j, l] = 0.0
                            s1[j, l] = 0.0
                            s2[j, l] = 0.0
                        for i in range(m):
                            nn = Nc[gi, k, j, i]
                            for l in range(L):
                                s0[j, l] += nn * xs[i, l]
                            if dampers:
                                dn = dNc[gi, k, j, i]
                                for l in range(L):
                                    s1[j, l] += nn * vs[i, l]
                                    s2[j, l] += dn * xs[i, l]
                # ---- vehicles: z*_n = (G0 + G1) g + Phi z*_{n-1} + (Phi W + G0 A^T) F_n
                for r in range(n2):
                    for l in range(L):
                        a_ = Ggl[r, l]
                        for c in range(n2):
                            a_ += Phil[r, c, l] * zs[c, l]
                        for j in range(nc):
                            a_ += PWl[r, j, l] * F[j, l]
                        z[r, l] = a_
                zs, z = z, zs
                if accelerating:
                    for r in range(nv):
                        ax0 = axd[gi, n, r]
                        ax1 = axd[gi, k, r]
                        for l in range(L):
                            fn[r, l] = pll[r, l] * ax0
                            f1[r, l] = pll[r, l] * ax1
                    for r in range(n2):
                        for l in range(L):
                            a_ = zs[r, l]
                            for c in range(nv):
                                a_ += G0l[r, c, l] * fn[c, l] + G1l[r, c, l] * f1[c, l]
                            zs[r, l] = a_
                # ---- Eq. 16, 18 in the force-free state: f0 = -k Delta* - c Delta'*
                if split:                               # the quasi-static modes' part of the sums
                    for c in range(3 if dampers else 1):
                        for j in range(nc):
                            for l in range(L):
                                wq[c, j, l] = 0.0
                    for a_i in range(nact):
                        ev = act[a_i]
                        for c in range(3 if dampers else 1):
                            for j in range(nc):
                                t_ = TW[gi, k, ev, c, j]
                                for l in range(L):
                                    wq[c, j, l] += amp[ev, l] * t_
                    if dampers:
                        for j in range(nc):
                            for c in range(nc):
                                x_ = Xq[gi, k, j, c]
                                for l in range(L):
                                    wq[1, j, l] += x_ * F[c, l]
                for j in range(nc):
                    r_ = rc[gi, k, j]
                    for l in range(L):
                        au = 0.0
                        for r in range(nv):
                            au += Al[j, r, l] * zs[r, l]
                        f0[j, l] = -ktl[j, l] * (au - s0[j, l] - wq[0, j, l] - r_)
                    if dampers:
                        V_ = Vc[gi, k, j]
                        rd_ = rdc[gi, k, j]
                        for l in range(L):
                            av = 0.0
                            for r in range(nv):
                                av += Al[j, r, l] * zs[nv + r, l]
                            f0[j, l] -= ctl[j, l] * (av - s1[j, l] - wq[1, j, l] - V_ * (s2[j, l] + wq[2, j, l]) - rd_)
                # ---- condensation: H = I + k (Zu + N B1 N^T) + c (Zv + N D1 N^T + V N' B1 N^T)
                _condensation(work, gi, k, ktl, ctl, Zul, Zvl, E1, E2, E3, Vc, dampers)
                # ---- H F = f0, every wheel on the road (elimination without pivoting, lane by lane
                # in vector form); a lane with a tensile force (or a vanishing pivot) by the active set
                if nc == 1:
                    for l in range(L):
                        F[0, l] = max(f0[0, l] / work[0, 0, l], 0.0)
                    for l in range(L):
                        if not work[0, 0, l] > 0.0:
                            _fallback(l, gi, k, ktl, ctl, Zul, Zvl, E1, E2, E3, Vc, dampers, f0, Hs, f0s, Fs,
                                      active, works, piv, idx)
                            F[0, l] = Fs[0]
                else:
                    for l in range(L):
                        _eliminate(work, f0, rhs, F, l, nc)
                    for l in range(L):
                        ok = True
                        for j in range(nc):
                            if not F[j, l] >= 0.0:      # tensile, or NaN from a vanishing pivot
                                ok = False
                        if not ok:
                            _fallback(l, gi, k, ktl, ctl, Zul, Zvl, E1, E2, E3, Vc, dampers, f0, Hs, f0s, Fs,
                                      active, works, piv, idx)
                            for j in range(nc):
                                F[j, l] = Fs[j]
                # ---- the state at t_{n+1}: p = -N^T F, q = xi* + b1 p, q' = xi'* + e p_n / h + d1 p,
                # fused with the next step's force-free part and the wheels' sums at t_{n+2}
                kn = k + 1 if k < n_int else k
                for l in range(L):
                    for j in range(nc):
                        s0[j, l] = 0.0
                        s1[j, l] = 0.0
                        s2[j, l] = 0.0
                for i in range(m):
                    a11i = a11[i]
                    a12i = a12[i]
                    a21i = a21[i]
                    a22i = a22[i]
                    b0i = b0[i]
                    b1i = b1[i]
                    d0ei = d0e[i]
                    d1i = d1[i]
                    ehi = eh[i]
                    # (two copies of the loop, the branch outside: one vector loop each)
                    if dampers:
                        for l in range(L):
                            pi = 0.0
                            for j in range(nc):
                                pi -= Nc[gi, k, j, i] * F[j, l]
                            qi = xs[i, l] + b1i * pi
                            qdi = vs[i, l] + ehi * p[i, l] + d1i * pi
                            q[i, l] = qi
                            qd[i, l] = qdi
                            p[i, l] = pi
                            x_ = a11i * qi + a12i * qdi + b0i * pi
                            v_ = a21i * qi + a22i * qdi + d0ei * pi
                            xs[i, l] = x_
                            vs[i, l] = v_
                            for j in range(nc):
                                s0[j, l] += Nc[gi, kn, j, i] * x_
                                s1[j, l] += Nc[gi, kn, j, i] * v_
                                s2[j, l] += dNc[gi, kn, j, i] * x_
                    else:
                        for l in range(L):
                            pi = 0.0
                            for j in range(nc):
                                pi -= Nc[gi, k, j, i] * F[j, l]
                            qi = xs[i, l] + b1i * pi
                            qdi = vs[i, l] + ehi * p[i, l] + d1i * pi
                            q[i, l] = qi
                            qd[i, l] = qdi
                            p[i, l] = pi
                            x_ = a11i * qi + a12i * qdi + b0i * pi
                            xs[i, l] = x_
                            vs[i, l] = a21i * qi + a22i * qdi + d0ei * pi
                            for j in range(nc):
                                s0[j, l] += Nc[gi, kn, j, i] * x_

    return integrate.Kernel(kernel, parallel=True)


@njit(cache=True, inline="always")
def _condensation(H, gi, k, ktl, ctl, Zul, Zvl, E1, E2, E3, Vc, dampers):
    """Every lane's H = I + k (Zu + E1) + c (Zv + E2 + V E3) at step k, into H (nc, nc, L)."""
    nc = H.shape[0]
    L = H.shape[2]
    for j in range(nc):
        if dampers:
            V_ = Vc[gi, k, j]
            for l in range(L):
                for c in range(nc):
                    H[j, c, l] = (ktl[j, l] * (Zul[j, c, l] + E1[gi, k, j, c])
                                  + ctl[j, l] * (Zvl[j, c, l] + E2[gi, k, j, c] + V_ * E3[gi, k, j, c]))
                H[j, j, l] += 1.0
        else:
            for l in range(L):
                for c in range(nc):
                    H[j, c, l] = ktl[j, l] * (Zul[j, c, l] + E1[gi, k, j, c])
                H[j, j, l] += 1.0


@njit(cache=True, inline="always")
def _eliminate(H, f0, rhs, F, l, nc):
    """Lane l of H F = f0 by Gaussian elimination without pivoting (H is overwritten; ``rhs``
    is scratch), as :func:`vbident.integrate._all_in_contact` for one member; ``nc`` is the
    kernel's constant, so that the loops here unroll inside the kernel's loop over the lanes."""
    for r in range(nc):
        rhs[r, l] = f0[r, l]
    for col in range(nc):
        for r in range(col + 1, nc):
            f_ = H[r, col, l] / H[col, col, l]
            for c in range(col + 1, nc):
                H[r, c, l] -= f_ * H[col, c, l]
            rhs[r, l] -= f_ * rhs[col, l]
    for r in range(nc - 1, -1, -1):
        a_ = rhs[r, l]
        for c in range(r + 1, nc):
            a_ -= H[r, c, l] * F[c, l]
        F[r, l] = a_ / H[r, r, l]


@njit(cache=True)
def _fallback(l, gi, k, ktl, ctl, Zul, Zvl, E1, E2, E3, Vc, dampers, f0, Hs, f0s, Fs, active, works, piv, idx):
    """Lane l's contact forces by the active set (lift-off, or a pivot the elimination without
    pivoting could not take), from its H rebuilt, into ``Fs``."""
    nc = Hs.shape[0]
    for j in range(nc):
        f0s[j] = f0[j, l]
        for c in range(nc):
            Hs[j, c] = ktl[j, l] * (Zul[j, c, l] + E1[gi, k, j, c])
            if dampers:
                Hs[j, c] += ctl[j, l] * (Zvl[j, c, l] + E2[gi, k, j, c] + Vc[gi, k, j] * E3[gi, k, j, c])
        Hs[j, j] += 1.0
    _contact_forces_outlined(Hs, f0s, active, Fs, works, piv, idx)
