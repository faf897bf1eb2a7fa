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


class InputError(VbidentError, ValueError):
    """A library function was given an argument it cannot use (also a ``ValueError``, for
    callers that catch those); the command line reports it like any other input error."""


def did_you_mean(word, options) -> str:
    """``"; did you mean 'x'?"`` naming the option closest to ``word`` (difflib, cutoff 0.6), or
    ``""`` when none is close (or ``word`` is not a string, or longer than 100 characters): the
    suggestion every "unknown key" message of a scenario or an event file ends with."""
    import difflib
    if not isinstance(word, str) or len(word) > 100:
        return ""
    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""
