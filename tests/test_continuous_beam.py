"""ContinuousBeamBridge (exact modes of a multi-span Euler-Bernoulli beam) against closed forms,
an independent Hermite-cubic finite-element model, static solutions and its own invariants."""

import doctest
import pickle
import time

import numpy as np
import pytest
from scipy.linalg import eigh
from scipy.optimize import brentq

import vbident.bridge.continuous
from vbident.bridge.beam import BeamBridge
from vbident.bridge.continuous import ContinuousBeamBridge
from vbident.bridge.modal import Bridge, ModalBridge

E, I, M = 3.0e10, 1.2, 5000.0          # Pa, m^4, kg/m
EI = E * I
C = np.sqrt(EI / M)


def roots(f, n, lo=0.5, step=0.05):
    """The first n roots of f above lo (sign changes on a fine grid, refined by brentq)."""
    out, a = [], lo
    while len(out) < n:
        b = a + step
        if np.sign(f(a)) != np.sign(f(b)):
            out.append(brentq(f, a, b, xtol=1e-15, rtol=1e-15))
        a = b
    return np.array(out)


CLAMPED = roots(lambda l: np.cos(l) * np.cosh(l) - 1.0, 4, lo=1.0)      # also free-free
PROPPED = roots(lambda l: np.sin(l) * np.cosh(l) - np.cos(l) * np.sinh(l), 5, lo=1.0)
CANTILEVER = roots(lambda l: np.cos(l) * np.cosh(l) + 1.0, 3)
CLAMPED_5 = brentq(lambda l: np.cos(l) * np.cosh(l) - 1.0, 17.2, 17.3, xtol=1e-15, rtol=1e-15)


def gauss_integral(bridge, f, n=200):
    """int f(x) dx over the beam for f(x) -> (points, ...) arrays, Gauss-Legendre per span."""
    g, w = np.polynomial.legendre.leggauss(n)
    xs = bridge.supports
    total = 0.0
    for a, b in zip(xs[:-1], xs[1:]):
        x = 0.5 * (b - a) * (g + 1.0) + a
        total = total + np.tensordot(0.5 * (b - a) * w, f(x), axes=(0, 0))
    return total


# --------------------------------------------------------------------------- finite elements
def hermite_fe(spans, ei, m, per_span):
    """Hermite-cubic beam elements with consistent mass, pinned supports (vertical dof removed
    at every support). Returns x of the nodes, K, M (full, 2 dofs per node) and the free dofs."""
    xs = np.concatenate([[0.0], np.cumsum(spans)])
    x = np.concatenate([np.linspace(xs[i], xs[i + 1], per_span + 1)[:-1] for i in range(len(spans))]
                       + [xs[-1:]])
    n = x.size
    K = np.zeros((2 * n, 2 * n))
    Mm = np.zeros((2 * n, 2 * n))
    for e in range(n - 1):
        h = x[e + 1] - x[e]
        ke = ei / h**3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                   [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
        me = m * h / 420 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                     [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
        d = slice(2 * e, 2 * e + 4)
        K[d, d] += ke
        Mm[d, d] += me
    support_nodes = [int(np.argmin(np.abs(x - s))) for s in xs]
    free = np.setdiff1d(np.arange(2 * n), [2 * j for j in support_nodes])
    return x, K, Mm, free


def fe_modes(spans, ei, m, per_span, n_modes):
    x, K, Mm, free = hermite_fe(spans, ei, m, per_span)
    lam, vec = eigh(K[np.ix_(free, free)], Mm[np.ix_(free, free)], subset_by_index=[0, n_modes - 1])
    full = np.zeros((K.shape[0], n_modes))
    full[free] = vec
    return x, np.sqrt(lam), full[0::2]


# --------------------------------------------------------------------------- 1. one span
def test_one_span_equals_simply_supported_closed_form():
    b = ContinuousBeamBridge((23.0,), E, I, M, modes=12, bottom_fibre=0.8)
    ref = BeamBridge(23.0, E, I, M, modes=12, bottom_fibre=0.8)
    assert isinstance(b, Bridge)
    assert np.max(np.abs(b.omega / ref.omega - 1.0)) < 1e-10
    assert np.max(np.abs(b.frequencies_hz / ref.frequencies_hz - 1.0)) < 1e-10
    x = np.linspace(-1.0, 24.0, 2001)
    for name in ("shapes_at", "slopes_at", "curvatures_at", "strains_at"):
        got, want = getattr(b, name)(x), getattr(ref, name)(x)
        assert got.shape == (x.size, 12)
        err = np.abs(got - want).max(axis=0) / np.abs(want).max(axis=0)
        assert err.max() < 1e-8, name
    assert np.all(b.shapes_at([-0.1, 23.1]) == 0.0)
    assert b.x_start == 0.0 and b.x_end == 23.0 and b.is_line and b.y_range is None
    assert b.has_strain and not ContinuousBeamBridge((23.0,), E, I, M).has_strain
    np.testing.assert_array_equal(b.supports, [0.0, 23.0])


# --------------------------------------------------------------------------- 2. two equal spans
def test_two_equal_spans_alternate_simply_supported_and_propped_cantilever():
    L = 17.0
    b = ContinuousBeamBridge((L, L), E, I, M, modes=10)
    lam = np.empty(10)
    lam[0::2] = np.arange(1, 6) * np.pi        # antisymmetric: each span simply supported
    lam[1::2] = PROPPED                        # symmetric: each span propped (clamped at middle)
    want = (lam / L) ** 2 * C
    assert np.max(np.abs(b.omega / want - 1.0)) < 1e-9
    np.testing.assert_allclose(PROPPED[:3], [3.92660231, 7.06858275, 10.21017612], atol=1e-8)
    # symmetry of the shapes about the middle support
    x = np.linspace(0.0, L, 101)
    left, right = b.shapes_at(x), b.shapes_at(2 * L - x)
    amp = np.abs(left).max(axis=0)
    assert np.max(np.abs(left[:, 0::2] + right[:, 0::2]) / amp[0::2]) < 1e-9   # antisymmetric
    assert np.max(np.abs(left[:, 1::2] - right[:, 1::2]) / amp[1::2]) < 1e-9   # symmetric


# --------------------------------------------------------------------------- 3. FE check
def test_three_unequal_spans_against_hermite_finite_elements():
    spans = (15.0, 20.0, 12.0)
    b = ContinuousBeamBridge(spans, E, I, M, modes=8)
    x, w_fe, phi_fe = fe_modes(spans, EI, M, 60, 8)
    rel = np.abs(b.omega / w_fe - 1.0)
    assert rel.max() < 1e-5
    phi = b.shapes_at(x)
    phi_fe = phi_fe * np.sign(np.sum(phi * phi_fe, axis=0))      # align the FE signs
    err = np.abs(phi - phi_fe).max(axis=0) / np.abs(phi).max(axis=0)
    assert err.max() < 1e-3
    # the sign convention: every mode leaves x = 0 upwards
    assert np.all(b.slopes_at(0.0)[0] > 0)


def test_thirty_modes_against_finer_finite_elements():
    """No frequency missed or duplicated by the Wittrick-Williams search."""
    spans = (15.0, 20.0, 12.0)
    b = ContinuousBeamBridge(spans, E, I, M, modes=30)
    _, w_fe, _ = fe_modes(spans, EI, M, 120, 30)
    assert np.max(np.abs(b.omega / w_fe - 1.0)) < 1e-4
    for n in (1, 10, 30):
        w = b.omega[n - 1]
        assert b.count_below(w * (1 - 1e-9)) == n - 1 and b.count_below(w * (1 + 1e-9)) == n


# --------------------------------------------------------------------------- 4. invariants
def test_orthonormality_supports_and_continuity():
    spans = (15.0, 20.0, 12.0)
    b = ContinuousBeamBridge(spans, E, I, M, modes=20)
    G = gauss_integral(b, lambda x: M * np.einsum("pi,pj->pij", b.shapes_at(x), b.shapes_at(x)))
    assert np.max(np.abs(G - np.eye(20))) < 1e-8
    xs = b.supports
    assert np.allclose(xs, [0.0, 15.0, 35.0, 47.0])
    amp = np.abs(b.shapes_at(np.linspace(0, 47, 4001))).max(axis=0)
    assert np.max(np.abs(b.shapes_at(xs)) / amp) < 1e-10
    d = 1e-9
    for name, tol in (("shapes_at", 1e-8), ("slopes_at", 1e-8), ("curvatures_at", 1e-6)):
        f = getattr(b, name)
        scale = np.abs(f(np.linspace(0, 47, 4001))).max(axis=0)
        jump = np.abs(f(xs[1:-1] - d) - f(xs[1:-1] + d)) / scale
        assert jump.max() < tol, name
    kappa = b.curvatures_at(xs[[0, -1]])
    kscale = np.abs(b.curvatures_at(np.linspace(0, 47, 4001))).max(axis=0)
    assert np.max(np.abs(kappa) / kscale) < 1e-9
    # a nonzero interior moment (not simply supported spans side by side)
    assert np.abs(b.curvatures_at(xs[1:-1])).max() > 0.1 * kscale.max()


# --------------------------------------------------------------------------- 5. static limit
def two_span_point_load(x, L, ei, P, a):
    """Exact deflection (up positive) of two equal spans L under a downward P at x = a < L."""
    bb = L - a
    MB = -P * a * bb * (L + a) / (4 * L**2)             # three-moment equation
    RA = (P * bb + MB) / L
    C1 = -(RA * L**3 / 6 - P * bb**3 / 6) / L
    D1 = -MB * L / 3
    assert RA * L**2 / 2 - P * bb**2 / 2 + C1 == pytest.approx(D1, rel=1e-12)   # slope continuity
    x = np.asarray(x, dtype=float)
    xi = x - L
    w1 = RA * x**3 / 6 - P * np.clip(x - a, 0, None) ** 3 / 6 + C1 * x
    w2 = MB * (xi**2 / 2 - xi**3 / (6 * L)) + D1 * xi
    return np.where(x <= L, w1, w2) / ei, MB


def test_static_limit_of_the_modal_sum():
    L, P, c = 18.0, 1.0e5, 0.9
    b = ContinuousBeamBridge((L, L), E, I, M, modes=60, bottom_fibre=c)
    x = np.linspace(0.0, 2 * L, 145)
    q = -P * b.shapes_at(L / 2)[0] / b.omega**2
    w = b.shapes_at(x) @ q
    exact, MB = two_span_point_load(x, L, EI, P, L / 2)
    assert MB == pytest.approx(-3 * P * L / 32)
    assert np.max(np.abs(w - exact)) < 5e-3 * np.abs(exact).max()
    assert w[36] == pytest.approx(exact[36], rel=5e-3)              # under the load
    assert np.max(w[x > L]) > 0                                      # the unloaded span lifts
    eps = b.strains_at(L) @ q
    assert eps[0] < 0                                                # hogging: compression
    assert eps[0] == pytest.approx(c * MB / EI, rel=0.03)


def test_member_dynamic_stiffness_static_and_mass_limits():
    L = 7.0
    K0 = ContinuousBeamBridge.member_dynamic_stiffness(0.0, L, EI, M)
    Ks = EI / L**3 * np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                               [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L * L, -6 * L, 4 * L * L]])
    assert np.max(np.abs(K0 - Ks)) < 1e-12 * np.abs(Ks).max()
    Mc = M * L / 420 * np.array([[156, 22 * L, 54, -13 * L], [22 * L, 4 * L * L, 13 * L, -3 * L * L],
                                 [54, 13 * L, 156, -22 * L], [-13 * L, -3 * L * L, -22 * L, 4 * L * L]])
    w = 0.02 * (1 / L) ** 2 * C         # lambda = sqrt(0.02): the series basis
    Kw = ContinuousBeamBridge.member_dynamic_stiffness(w, L, EI, M)
    assert np.max(np.abs(Kw - (Ks - w**2 * Mc))) < 1e-6 * np.abs(w**2 * Mc).max()
    for lam in (1.5, 2.5, 30.0, 300.0):   # both bases: exactly symmetric and finite
        Kl = ContinuousBeamBridge.member_dynamic_stiffness(lam**2 / L**2 * C, L, EI, M)
        assert np.all(np.isfinite(Kl)) and np.allclose(Kl, Kl.T, rtol=0, atol=1e-12 * np.abs(Kl).max())
    # against B A^-1 built here from sin, cos, sinh, cosh (moderate lambda: well conditioned)
    for lam in (0.7, 2.5, 6.0, 9.0):
        b = lam / L
        def ends(x):
            s_, c_, sh, ch = np.sin(b * x), np.cos(b * x), np.sinh(b * x), np.cosh(b * x)
            return [np.array(v) for v in ([s_, c_, sh, ch], [b * c_, -b * s_, b * ch, b * sh],
                                          [-b**2 * s_, -b**2 * c_, b**2 * sh, b**2 * ch],
                                          [-b**3 * c_, b**3 * s_, b**3 * ch, b**3 * sh])]
        e0, e1 = ends(0.0), ends(L)
        A = np.array([e0[0], e0[1], e1[0], e1[1]])
        B = EI * np.array([e0[3], -e0[2], -e1[3], e1[2]])
        want = B @ np.linalg.inv(A)
        got = ContinuousBeamBridge.member_dynamic_stiffness(b**2 * C, L, EI, M)
        assert np.max(np.abs(got - want)) < 1e-9 * np.abs(want).max(), lam
    n = ContinuousBeamBridge.clamped_clamped_count(np.array([1.0, 4.7, 4.8, 7.8, 7.9, 11.1, 500.0]))
    assert list(n[:6]) == [0, 0, 1, 1, 2, 3] and n[6] == 158     # roots ~ (k + 1/2) pi


# --------------------------------------------------------------------------- springs
def test_rotational_springs_clamped_limit():
    L = 12.0
    want = (CLAMPED / L) ** 2 * C
    clamped = ContinuousBeamBridge((L,), E, I, M, modes=4, support_rotational_stiffness=np.inf)
    assert np.max(np.abs(clamped.omega / want - 1.0)) < 1e-10
    stiff = ContinuousBeamBridge((L,), E, I, M, modes=4, support_rotational_stiffness=1e9 * EI / L)
    assert np.max(np.abs(stiff.omega / want - 1.0)) < 1e-7
    x = np.linspace(0, L, 201)
    assert np.max(np.abs(stiff.shapes_at(x) - clamped.shapes_at(x))) < 1e-6 * np.abs(clamped.shapes_at(x)).max()
    assert np.abs(clamped.slopes_at([0.0, L])).max() < 1e-9 * np.abs(clamped.slopes_at(x)).max()
    # clamped entry: the sign falls to the curvature at x = 0
    assert np.all(clamped.curvatures_at(0.0)[0] > 0)
    # a soft rotational spring lies between pinned and clamped
    mid = ContinuousBeamBridge((L,), E, I, M, modes=4, support_rotational_stiffness=EI / L)
    pinned = ContinuousBeamBridge((L,), E, I, M, modes=4)
    assert np.all(pinned.omega < mid.omega) and np.all(mid.omega < clamped.omega)
    # the Wittrick-Williams count with springs agrees with the refined frequencies
    both = ContinuousBeamBridge((L, 0.6 * L), E, I, M, modes=8,
                                support_rotational_stiffness=(EI / L, 0, 3 * EI / L),
                                support_stiffness=(np.inf, 50 * EI / L**3, 20 * EI / L**3))
    for n, w in enumerate(both.omega):
        assert both.count_below(w * (1 - 1e-6)) == n and both.count_below(w * (1 + 1e-6)) == n + 1


def test_vertical_springs_bounce_pitch_and_rigid_limit():
    L = 20.0
    k = 1e-6 * (np.pi**4 * EI / L**3)        # bounce at ~1.4e-3 of the first bending frequency
    b = ContinuousBeamBridge((L,), E, I, M, modes=3, support_stiffness=k)
    assert b.omega[0] == pytest.approx(np.sqrt(2 * k / (M * L)), rel=1e-5)
    assert b.omega[1] == pytest.approx(np.sqrt(6 * k / (M * L)), rel=1e-5)
    assert b.omega[2] == pytest.approx((CLAMPED[0] / L) ** 2 * C, rel=1e-5)   # free-free bending
    x = np.linspace(0, L, 101)
    s = b.shapes_at(x)
    assert np.allclose(s[:, 0], 1 / np.sqrt(M * L), rtol=1e-4)                 # rigid bounce
    assert np.allclose(s[:, 1], np.sqrt(12 / (M * L)) * (x - L / 2) / L, atol=1e-4 / np.sqrt(M * L))
    G = gauss_integral(b, lambda x: M * np.einsum("pi,pj->pij", b.shapes_at(x), b.shapes_at(x)))
    assert np.max(np.abs(G - np.eye(3))) < 1e-8
    # very stiff vertical springs: the rigid supports
    spans = (15.0, 20.0, 12.0)
    rigid = ContinuousBeamBridge(spans, E, I, M, modes=6)
    dev = {}
    for f in (1e9, 1e11):
        stiff = ContinuousBeamBridge(spans, E, I, M, modes=6, support_stiffness=f * EI / 15.0**3)
        dev[f] = stiff.omega / rigid.omega - 1.0
    assert np.all(dev[1e9] < 0) and np.max(np.abs(dev[1e11])) < 1e-8
    np.testing.assert_allclose(dev[1e9] / dev[1e11], 100.0, rtol=1e-2)       # compliance ~ 1/k
    x = np.linspace(0, 47, 471)
    assert np.max(np.abs(stiff.shapes_at(x) - rigid.shapes_at(x))) < 1e-6 * np.abs(rigid.shapes_at(x)).max()
    # mixed: infinite entries are rigid, finite ones springs
    k = 1e9 * EI / 15.0**3
    mixed = ContinuousBeamBridge(spans, E, I, M, modes=6, support_stiffness=(np.inf, k, np.inf, k))
    d = mixed.omega / rigid.omega - 1.0
    assert np.all(d < 0) and np.all(d > dev[1e9])       # softer than rigid, stiffer than all springs


def test_free_joints_change_nothing():
    """A beam cut into more spans joined by 'supports' that restrain nothing (no vertical, no
    rotational stiffness) is the same beam: the continuity and balance conditions, and the
    Wittrick-Williams count with other spans' poles. Soft end springs put the 18th frequency
    within 2e-8 of a clamped-clamped frequency of the 10 m spans (a pole of their stiffness)."""
    k = 1e5
    b = ContinuousBeamBridge((10.0, 10.0, 10.0), E, I, M, modes=30, support_stiffness=k)
    cut = ContinuousBeamBridge((5.0,) * 6, E, I, M, modes=30, support_stiffness=(k, 0, k, 0, k, 0, k),
                               support_rotational_stiffness=0.0)
    assert np.max(np.abs(cut.omega / b.omega - 1.0)) < 1e-12
    lam = 10.0 * (b.omega[17] ** 2 * M / EI) ** 0.25
    assert abs(lam / CLAMPED_5 - 1.0) < 3e-8
    x = np.linspace(0, 30, 601)
    assert np.max(np.abs(cut.shapes_at(x) - b.shapes_at(x))) < 1e-9 * np.abs(b.shapes_at(x)).max()
    assert np.max(np.abs(cut.curvatures_at(x) - b.curvatures_at(x))) < 1e-8 * np.abs(b.curvatures_at(x)).max()
    G = gauss_integral(b, lambda x: M * np.einsum("pi,pj->pij", b.shapes_at(x), b.shapes_at(x)))
    assert np.max(np.abs(G - np.eye(30))) < 1e-8
    # unequal cuts, rigid supports
    r = ContinuousBeamBridge((15.0, 20.0, 12.0), E, I, M, modes=12)
    rc = ContinuousBeamBridge((15.0, 7.0, 13.0, 12.0), E, I, M, modes=12,
                              support_stiffness=(np.inf, np.inf, 0.0, np.inf, np.inf))
    assert np.max(np.abs(rc.omega / r.omega - 1.0)) < 1e-12


def test_cantilever_and_repeated_frequencies():
    L = 9.0
    cant = ContinuousBeamBridge((L,), E, I, M, modes=3, support_stiffness=(np.inf, 0.0),
                                support_rotational_stiffness=(np.inf, 0.0))
    assert np.max(np.abs(cant.omega / ((CANTILEVER / L) ** 2 * C) - 1.0)) < 1e-10
    assert np.all(cant.curvatures_at(0.0)[0] > 0)          # the sign rule at a clamped entry
    # two equal spans isolated by a clamped middle support: every frequency twice
    iso = ContinuousBeamBridge((L, L), E, I, M, modes=6, support_rotational_stiffness=(0.0, np.inf, 0.0))
    want = np.repeat((PROPPED[:3] / L) ** 2 * C, 2)
    assert np.max(np.abs(iso.omega / want - 1.0)) < 1e-10
    G = gauss_integral(iso, lambda x: M * np.einsum("pi,pj->pij", iso.shapes_at(x), iso.shapes_at(x)))
    assert np.max(np.abs(G - np.eye(6))) < 1e-8
    # every mode of a span clamped at both ends: the frequencies are poles of the dynamic stiffness
    cc = ContinuousBeamBridge((L, 2 * L), E, I, M, modes=5, support_rotational_stiffness=np.inf)
    lam = np.sort(np.concatenate([CLAMPED, CLAMPED / 2]))[:5]    # in units of 1/L
    assert np.max(np.abs(cc.omega / ((lam / L) ** 2 * C) - 1.0)) < 1e-10


# --------------------------------------------------------------------------- 6. to_modal
def test_to_modal_reproduces_the_exact_shapes():
    spans = (15.0, 20.0, 12.0)
    b = ContinuousBeamBridge(spans, E, I, M, modes=10, damping_ratio=0.02, bottom_fibre=0.7)
    mb = b.to_modal()
    assert isinstance(mb, ModalBridge)
    assert np.all(np.isin(b.supports, mb.x))
    np.testing.assert_allclose(mb.frequencies_hz, b.frequencies_hz, rtol=0)
    np.testing.assert_allclose(mb.damping_ratios, 0.02)
    xn = 0.5 * (mb.x[1:] + mb.x[:-1])                  # between the nodes
    for name, tol in (("shapes_at", 1e-4), ("slopes_at", 1e-3)):
        got, want = getattr(mb, name)(xn, 0.0), getattr(b, name)(xn)
        assert np.max(np.abs(got - want).max(axis=0) / np.abs(want).max(axis=0)) < tol, name
    # strain, which has a kink over each interior support (the reaction): the graded nodes
    xt = np.linspace(0.0, 47.0, 20001)
    got, want = mb.strains_at(xt, 0.0), b.strains_at(xt)
    assert np.max(np.abs(got - want).max(axis=0) / np.abs(want).max(axis=0)) < 1e-4
    small = b.to_modal(n_nodes=101)
    assert small.x.size == 101 and np.all(np.isin(b.supports, small.x))
    assert b.to_modal(n_nodes=13).x.size == 13
    odd = ContinuousBeamBridge((100.0, 1.0), E, I, M, modes=2).to_modal(n_nodes=9)
    assert odd.x.size == 9 and np.count_nonzero(odd.x > 100.0) == 4      # 4 intervals at least


def test_fifty_modes_build_fast_and_stay_orthonormal():
    spans = (15.0, 20.0, 12.0)
    ContinuousBeamBridge(spans, E, I, M, modes=2)
    t = time.perf_counter()
    b = ContinuousBeamBridge(spans, E, I, M, modes=50)
    elapsed = time.perf_counter() - t
    assert elapsed < 3.0                                  # ~0.15 s measured
    assert np.all(np.diff(b.omega) > 0)
    G = gauss_integral(b, lambda x: M * np.einsum("pi,pj->pij", b.shapes_at(x), b.shapes_at(x)), n=300)
    assert np.max(np.abs(G - np.eye(50))) < 1e-8
    assert b.count_below(b.omega[-1] * 1.000001) == 50


# --------------------------------------------------------------------------- 7. bad input
@pytest.mark.parametrize("kwargs, name", [
    (dict(spans=()), "spans"),
    (dict(spans=20.0), "spans"),
    (dict(spans=(10.0, -3.0)), r"spans\[1\]"),
    (dict(spans=((10.0, 2.0), 3.0)), "spans"),
    (dict(spans=(10.0, np.inf)), r"spans\[1\]"),
    (dict(spans=(10.0, "a")), r"spans\[1\]"),
    (dict(youngs_modulus=0.0), "youngs_modulus"),
    (dict(second_moment=np.nan), "second_moment"),
    (dict(mass_per_length=-1.0), "mass_per_length"),
    (dict(modes=0), "modes"),
    (dict(modes=2.5), "modes"),
    (dict(damping_ratio=-0.1), "damping_ratio"),
    (dict(damping_ratio=(0.01, 0.02)), "damping_ratio"),
    (dict(bottom_fibre=0.0), "bottom_fibre"),
    (dict(support_stiffness=(1e9, 1e9)), "support_stiffness"),
    (dict(support_stiffness=-1.0), r"support_stiffness\[0\]"),
    (dict(support_rotational_stiffness=(0.0, np.nan, 0.0)), r"support_rotational_stiffness\[1\]"),
    (dict(support_stiffness=(np.inf, 0.0, 0.0)), "rigid body"),
    (dict(support_stiffness=0.0, support_rotational_stiffness=np.inf), "rigid body"),
])
def test_bad_input_names_the_argument(kwargs, name):
    args = dict(spans=(10.0, 12.0), youngs_modulus=E, second_moment=I, mass_per_length=M, modes=3)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        ContinuousBeamBridge(**args)


def test_other_errors_and_value_semantics():
    b = ContinuousBeamBridge([10.0, 12.0], E, I, M, modes=3, damping_ratio=[0.01, 0.02, 0.03])
    assert b.spans == (10.0, 12.0) and b.damping_ratio == (0.01, 0.02, 0.03)
    assert b == ContinuousBeamBridge((10.0, 12.0), E, I, M, modes=3, damping_ratio=(0.01, 0.02, 0.03))
    assert hash(b) == hash(ContinuousBeamBridge((10.0, 12.0), E, I, M, 3, (0.01, 0.02, 0.03)))
    np.testing.assert_allclose(b.damping_ratios, [0.01, 0.02, 0.03])
    with pytest.raises(ValueError, match="bottom_fibre"):
        b.strains_at(5.0)
    with pytest.raises(ValueError, match="n_nodes"):
        b.to_modal(n_nodes=5)
    with pytest.raises(AttributeError):
        b.modes = 4
    c = pickle.loads(pickle.dumps(b))                    # e.g. to dask workers
    assert c == b and np.array_equal(c.shapes_at([3.0, 15.0]), b.shapes_at([3.0, 15.0]))


def test_docstring_example():
    failures, tried = doctest.testmod(vbident.bridge.continuous, optionflags=doctest.ELLIPSIS)
    assert tried > 0 and failures == 0


# --------------------------------------------------------------------------- in a scenario
def test_scenario_two_span_crawl_is_the_static_influence_line(tmp_path):
    """``[bridge] kind = "beam"`` with ``spans``: a moving force at crawl speed over two equal
    spans reads, at a sensor in span 1, the exact static influence line (the deflection under
    the load at the sensor, by Maxwell's reciprocity) -- over both spans, the uplift over
    span 2 included."""
    from vbident.scenario import load_scenario

    L, P = 20.0, 1.0e5
    mass = P / 9.81
    k = mass * (2 * np.pi * 0.01) ** 2                   # 0.01 Hz: the contact force stays P
    (tmp_path / "s.toml").write_text(f"""
[bridge]
kind = "beam"
spans = [{L}, {L}]
youngs_modulus = {E}
second_moment = {I}
mass_per_length = {M}
modes = 20
damping_ratio = 0.05
[[vehicles]]
model = "sdof"
mass = {mass}
stiffness = {k}
speed = 0.5
[[sensors]]
name = "s"
kind = "displacement"
x = 8.0
[simulation]
dt = 0.02
""")
    built = load_scenario(tmp_path / "s.toml")
    assert isinstance(built.bridge, ContinuousBeamBridge) and built.bridge.x_end == 2 * L
    res = built.crossing().simulate()
    a = np.clip(res.time * 0.5, 0.0, 2 * L)
    line, _ = two_span_point_load(a, L, EI, P, 8.0)     # deflection at a under P at the sensor
    got = res.response("s")
    assert np.max(np.abs(got - line)) < 0.01 * np.abs(line).max()
    assert got[a > L].max() > 0.5 * line[a > L].max() > 0      # the uplift while on span 2
