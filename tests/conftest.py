"""Test set-up: matplotlib draws off-screen. The library's plot functions never pick a backend
(tests/test_plots.py checks it); the tests, like the command line, choose Agg -- set here,
before anything imports matplotlib, and inherited by the command lines the tests start."""

import os
import sys

os.environ["MPLBACKEND"] = "Agg"
if "matplotlib" in sys.modules:                 # imported already (a plugin): select it directly
    import matplotlib
    matplotlib.use("Agg")
