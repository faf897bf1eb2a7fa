"""Test set-up: matplotlib draws off-screen. The library's plot functions never pick a backend
(tests/test_plots.py checks it); the tests, like the command line, choose Agg -- set here,
before anything imports matplotlib, and inherited by the command lines the tests start."""

import os
import sys

os.environ["MPLBACKEND"] = "Agg"
if "matplotlib" in sys.modules:                 # imported already (a plugin): select it directly
    import matplotlib
    matplotlib.use("Agg")

import pytest  # noqa: E402


def pytest_configure(config):
    """Before any test (in the controlling process, not in each xdist worker): compile the
    simulation kernels that are not in numba's cache yet, two at a time in processes of their own
    (``vbident.precompile``, what ``vbident compile`` does). A fresh clone otherwise compiles them
    inside the tests, one by one as the tests reach them and at times the same kernel in both
    workers at once; a checkout whose kernels are cached only checks them (well under a second)."""
    if hasattr(config, "workerinput"):
        return
    from vbident import precompile

    def starting(missing, _):
        sys.stderr.write(f"compiling the {', '.join(missing)} simulation kernels before the tests "
                         "(once per checkout and CPU model)\n")
    precompile.compile_kernels(precompile.KERNELS, starting=starting)


@pytest.fixture(autouse=True)
def _no_compile_notice_left_behind():
    """A command line run in-process (typer's CliRunner) sets the simulator's compile notice
    (``integrate.COMPILE_NOTICE``) for the rest of its process, as a real command's process
    ends with it; each test starts without it."""
    yield
    from vbident import integrate

    integrate.COMPILE_NOTICE = None
