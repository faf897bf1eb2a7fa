"""Exceptions that the command line turns into one clear message and exit code 2."""


class VbidentError(Exception):
    """Base class of every error caused by bad input (a scenario, a data file, an argument).

    The message is complete on its own: it names the key or column, the value found and what
    is allowed. The command line prints it to stderr and exits with code 2.
    """


class ScenarioError(VbidentError):
    """A scenario file (or a file it names) is invalid."""


class DataFileError(VbidentError):
    """A data file (modal file, road profile, measured responses) is invalid."""
