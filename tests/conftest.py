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


@pytest.fixture(autouse=True)
def _no_compile_notice_left_behind():
    """A command line run in-process (typer's CliRunner) sets the simulator's compile notice
    (``integrate.COMPILE_NOTICE``) for the rest of its process, as a real command's process
    ends with it; each test starts without it."""
    yield
    from vbident import integrate

    integrate.COMPILE_NOTICE = None
