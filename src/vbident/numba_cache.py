"""numba's on-disk cache made to hold the parallel kernels' code as compiled.

A numba function with ``parallel=True`` compiles its ``prange`` loop into a separate function
(the parfor "gufunc") in a library of its own, which two wrapper libraries and then the
function's own library link in. numba links a library by copying its LLVM module into the
linking one, after that library's machine code was generated (which rewrites its module in
place, CodeGenPrepare and the like), and then optimizes the linking module again, the copy
included. The process that compiles a kernel runs the gufunc's own, once-optimized code (the
first definition of the symbol), but the cache stores the function's library only, whose copy of
the gufunc was optimized three times and prepared for code generation twice, and that copy is
what every later process loads. For the SDOF's lanes kernel it ran 1.7 times slower (12.3 against
7.3 ms per call of 200 members on one thread, the same process alternating the two;
docs/performance.md, "tenth session").

:func:`faithful` fixes this for the compiles inside its block: a library that links a parfor
gufunc (directly or through its wrappers) is optimized with its other libraries linked in, as
before, and the gufunc's libraries are linked in afterwards, not optimized again; and a library
in the gufunc's chain keeps a copy of its optimized module for linking before its machine code
is generated. The cached library then holds the gufunc's code as its own library compiled it, and
a later process runs the same code as the compiling one (measured, and
tests/test_numba_cache.py checks the order of the steps). Only compiles inside the block are
affected (the simulator opens it around a kernel's first call in a process). The override
replicates numba's own ``CPUCodeLibrary.finalize`` step by step, so it is installed only where
that function's source is one it was written against (:data:`KNOWN_FINALIZE`: numba 0.68.1); with
any other numba the block does nothing and numba caches as it always did.
"""

from __future__ import annotations

from contextlib import contextmanager

KNOWN_FINALIZE = frozenset({"4b4c34b83488a72f"})
"""The first 16 hex digits of the SHA-256 of ``inspect.getsource(CPUCodeLibrary.finalize)`` in
the numba versions the override replicates (0.68.1; a new numba version's is added once its
finalize has been read against :func:`_finalize` and tests/test_numba_cache.py passes)."""

_ACTIVE = 0                 # open blocks; the override acts only while > 0
_ORIGINAL = None            # numba's CPUCodeLibrary.finalize, once the override is installed
_NEEDED = ("_linking_libraries", "_optimize_final_module", "_finalize_final_module", "_final_module",
           "_reload_init", "_raise_if_finalized", "_get_module_for_linking", "_codegen")


def _in_parfor_chain(library, seen=None) -> bool:
    """Whether ``library`` is a parfor gufunc's or links one, directly or through others."""
    if library.name.startswith("__numba_parfor_gufunc"):
        return True
    seen = set() if seen is None else seen
    if id(library) in seen:
        return False
    seen.add(id(library))
    return any(_in_parfor_chain(other, seen) for other in library._linking_libraries)


def _linking_copy(module):
    """What numba's ``_get_module_for_linking`` makes of a finalized library's module (a clone
    with its defined external functions made ``linkonce_odr``), taken before code generation."""
    import llvmlite.binding as ll

    names = [fn.name for fn in module.functions if not fn.is_declaration and fn.linkage == ll.Linkage.external]
    module = module.clone()
    for name in names:
        module.get_function(name).linkage = "linkonce_odr"
    return module


def _link(library, others, seen) -> None:
    for other in others:
        if other not in seen:
            library._reload_init.update(other._reload_init)     # as numba's finalize
            seen.add(other)
            library._final_module.link_in(other._get_module_for_linking(), preserve=True)


def _finalize(library):
    """The override of ``CPUCodeLibrary.finalize`` (numba's own outside :func:`faithful` and for
    libraries outside a parfor chain)."""
    if not _ACTIVE or not all(hasattr(library, a) for a in _NEEDED) or not _in_parfor_chain(library):
        return _ORIGINAL(library)
    from numba.core.compiler_lock import require_global_compiler_lock

    require_global_compiler_lock()
    library._codegen._check_llvm_bugs()
    library._raise_if_finalized()
    seen: set = set()
    in_chain = [_in_parfor_chain(other) for other in library._linking_libraries]
    _link(library, [o for o, c in zip(library._linking_libraries, in_chain) if not c], seen)
    library._optimize_final_module()
    _link(library, [o for o, c in zip(library._linking_libraries, in_chain) if c], seen)   # optimized: not again
    library._final_module.verify()
    library._shared_module = _linking_copy(library._final_module)   # before code generation
    library._finalize_final_module()


def _install() -> bool:
    """Install the override once; False where numba's internals are not the expected ones."""
    global _ORIGINAL
    if _ORIGINAL is not None:
        return True
    try:
        import hashlib
        import inspect

        from numba.core import codegen

        cls = codegen.CPUCodeLibrary
        if not all(hasattr(cls, a) for a in ("finalize", "_optimize_final_module", "_finalize_final_module",
                                             "_get_module_for_linking")):
            return False
        digest = hashlib.sha256(inspect.getsource(cls.finalize).encode()).hexdigest()[:16]
        if digest not in KNOWN_FINALIZE:            # another numba's finalize: not replicated
            return False
    except (ImportError, OSError, TypeError):
        return False
    _ORIGINAL = cls.finalize
    cls.finalize = _finalize
    return True


@contextmanager
def faithful(dispatcher=None):
    """Compiles inside the block are cached as compiled (see the module's docstring). With a
    numba dispatcher that has already run in this process, the block changes nothing (no
    compile can happen in it)."""
    global _ACTIVE
    if dispatcher is not None and getattr(dispatcher, "overloads", None):
        yield
        return
    if not _install():
        yield
        return
    _ACTIVE += 1
    try:
        yield
    finally:
        _ACTIVE -= 1
