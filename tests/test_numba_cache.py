"""vbident.numba_cache: a parallel kernel's library is optimized before its parfor gufunc is
linked in (so the copy that numba caches is not optimized again), and the gufunc's chain keeps
its optimized module for linking before code generation; outside its block numba is unchanged."""

import numpy as np
import pytest
from numba import njit, prange
from numba.core import codegen

from vbident import integrate, integrate_lanes, numba_cache


def _parallel_kernel():
    """A fresh parallel function (a new dispatcher each call: nothing compiled yet)."""

    @njit(parallel=True)
    def scaled_sum(a, out):
        for i in prange(a.shape[0]):
            acc = 0.0
            for j in range(a.shape[1]):
                acc += 2.0 * a[i, j]
            out[i] = acc

    return scaled_sum


@pytest.fixture
def steps(monkeypatch):
    """Records, per library, the functions its module defines when it is optimized, and whether
    it holds a module for linking when its machine code is generated."""
    seen = []
    optimize = codegen.CPUCodeLibrary._optimize_final_module
    finalize_module = codegen.CPUCodeLibrary._finalize_final_module

    def spy_optimize(library):
        defined = [f.name for f in library._final_module.functions if not f.is_declaration]
        seen.append(("optimize", library.name, defined))
        return optimize(library)

    def spy_finalize(library):
        seen.append(("codegen", library.name, library._shared_module is not None))
        return finalize_module(library)

    monkeypatch.setattr(codegen.CPUCodeLibrary, "_optimize_final_module", spy_optimize)
    monkeypatch.setattr(codegen.CPUCodeLibrary, "_finalize_final_module", spy_finalize)
    return seen


def _optimized_with(seen, name):
    """The functions defined in library ``name``'s module when it was optimized."""
    [defined] = [d for step, lib, d in seen if step == "optimize" and lib.endswith(name)]
    return defined


def _gufuncs(names):
    return [n for n in names if "__numba_parfor_gufunc" in n]


def test_the_kernels_library_is_optimized_without_its_gufunc_and_numbas_default_with_it(steps):
    assert numba_cache._install(), (
        "this numba's CPUCodeLibrary.finalize is not one numba_cache replicates (KNOWN_FINALIZE): "
        "read it against numba_cache._finalize and add its hash, or the SDOF's cached lanes kernel "
        "runs up to 1.7x slower")
    a = np.arange(12.0).reshape(4, 3)
    out = np.zeros(4)
    plain = _parallel_kernel()
    plain(a, out)                                   # numba's own finalize: the gufunc is re-optimized
    np.testing.assert_allclose(out, 2 * a.sum(axis=1))
    assert _gufuncs(_optimized_with(steps, "scaled_sum"))
    steps.clear()
    faithful = _parallel_kernel()
    out[:] = 0.0
    with numba_cache.faithful(faithful):
        faithful(a, out)
    np.testing.assert_allclose(out, 2 * a.sum(axis=1))           # the same results
    assert _optimized_with(steps, "scaled_sum")                 # its own code was optimized
    assert not _gufuncs(_optimized_with(steps, "scaled_sum"))   # but not the linked gufunc again
    chain = [has for step, lib, has in steps if step == "codegen"
             and (lib.startswith("__numba_parfor_gufunc") or lib == "parallelgufuncwrapper")]
    assert chain and all(chain)                     # modules for linking taken before code generation
    assert numba_cache._ACTIVE == 0


def test_the_block_does_nothing_for_a_kernel_that_already_ran_or_outside_it(steps, monkeypatch):
    a = np.ones((3, 2))
    out = np.zeros(3)
    kernel = _parallel_kernel()
    kernel(a, out)                                  # compiled outside any block: numba's default
    with numba_cache.faithful(kernel):
        assert numba_cache._ACTIVE == 0             # nothing can compile: the block is inert
        kernel(a, out)
    assert _gufuncs(_optimized_with(steps, "scaled_sum"))
    monkeypatch.setattr(numba_cache, "_install", lambda: False)   # numba internals not recognised
    other = _parallel_kernel()
    with numba_cache.faithful(other):
        assert numba_cache._ACTIVE == 0
        other(a, out)
    np.testing.assert_allclose(out, 4.0)


def test_the_simulator_compiles_its_kernels_inside_the_block(monkeypatch):
    """Every kernel call goes through ``integrate.compiling``, which opens the block for the
    dispatcher it is about to call."""
    from vbident import BeamBridge, Crossing, Sensor, Vehicle

    opened = []
    faithful = numba_cache.faithful

    def spy(dispatcher=None):
        opened.append(dispatcher)
        return faithful(dispatcher)

    monkeypatch.setattr(numba_cache, "faithful", spy)
    car = Vehicle("sdof", {"mass": 5000.0, "stiffness": 1e6, "damping": 500.0}, speed=20.0)
    bridge = BeamBridge(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0, modes=5)
    for integrator in ("exact", "newmark", "rk4"):
        Crossing(bridge, [car], [Sensor("d", "displacement", 12.5)], dt=2e-3, duration=0.1,
                 integrator=integrator).simulate()
    assert len(opened) == 3
    assert opened[1] is integrate.newmark_kernel and opened[2] is integrate.rk4_kernel
    kernels = list(integrate._EXACT_KERNELS.values()) + list(integrate_lanes._KERNELS.values())
    assert any(opened[0] is k.dispatcher for k in kernels)


def test_the_override_is_installed_only_over_the_finalize_it_replicates(monkeypatch):
    """Against another numba's ``CPUCodeLibrary.finalize`` (its source's hash not in
    KNOWN_FINALIZE) the override is not installed and the block does nothing."""
    monkeypatch.setattr(numba_cache, "_ORIGINAL", None)
    monkeypatch.setattr(numba_cache, "KNOWN_FINALIZE", frozenset())
    monkeypatch.setattr(codegen.CPUCodeLibrary, "finalize", codegen.CPUCodeLibrary.finalize)
    before = codegen.CPUCodeLibrary.finalize
    assert numba_cache._install() is False
    assert codegen.CPUCodeLibrary.finalize is before
    with numba_cache.faithful():
        assert numba_cache._ACTIVE == 0
