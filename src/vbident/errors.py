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


class BudgetError(InputError):
    """The work asked for would exceed a limit of :mod:`vbident.budget` (memory, time steps,
    FE mesh size, road harmonics, an event's record length), found before any of it is done.
    The message names the key and its value, the estimate, the limit, and how to raise it."""


def did_you_mean(word, options) -> str:
    """``"; did you mean 'x'?"`` naming the option closest to ``word`` (difflib, cutoff 0.6), or
    ``""`` when none is close (or ``word`` is not a string, or longer than 100 characters): the
    suggestion every "unknown key" message of a scenario or an event file ends with."""
    import difflib
    if not isinstance(word, str) or len(word) > 100:
        return ""
    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


# ---------------------------------------------------------------------------- message helpers
SHOWN_CHARACTERS = 80
"""A value in a message is cut to about this many characters (``shown``)."""
SHOWN_PATH_CHARACTERS = 200
"""A file name in a message is cut to about this many characters (``shown_path``)."""
MAX_MESSAGE_CHARACTERS = 2000
"""A message of one line per problem is cut to about this many characters (``joined_problems``)."""


def _plain(v):
    """A numpy scalar or 0-d array as the Python value it holds (else ``v``)."""
    item = getattr(v, "item", None)
    if item is not None and getattr(v, "ndim", None) == 0 and type(v).__module__ == "numpy":
        return item()
    return v


def shown(value, limit: int = SHOWN_CHARACTERS) -> str:
    """``value`` for a message: its ``repr`` with numbers as plain Python values (``-10.0``, never
    ``np.float64(-10.0)``), a huge integer by its size, a container without building the repr of
    all of it, cut to about ``limit`` characters with the full length said."""
    v = _plain(value)
    if isinstance(v, int) and not isinstance(v, bool) and v.bit_length() > 200:
        return f"<an integer of about {int(v.bit_length() * 0.30103) + 1:,} digits>"
    if isinstance(v, str):
        text = repr(v[:limit + 1])
        return text if len(v) <= limit else f"{text[:limit]}... ({len(v):,} characters)"
    if isinstance(v, (list, tuple)):
        inner = ", ".join(shown(x, limit) for x in v[:6])
        text = ("[" if isinstance(v, list) else "(") + inner + (", ..." if len(v) > 6 else "") + \
            ("]" if isinstance(v, list) else ")")
        if len(text) > limit or len(v) > 6:
            text = (text if len(text) <= limit else text[:limit] + "...") + f" ({len(v):,} items)"
        return text
    if isinstance(v, dict):
        items = list(v.items())[:4]
        inner = ", ".join(f"{shown(k, 30)}: {shown(x, 30)}" for k, x in items)
        text = "{" + inner + (", ..." if len(v) > 4 else "") + "}"
        return text if len(text) <= limit else text[:limit] + f"... ({len(v):,} keys)"
    if hasattr(v, "shape") and hasattr(v, "dtype"):
        return f"<array of shape {tuple(v.shape)}, dtype {v.dtype}>"
    text = repr(v)
    return text if len(text) <= limit else text[:limit] + f"... ({len(text):,} characters)"


def shown_path(path) -> str:
    """A file name for a message, quoted, cut to a readable length."""
    text = str(path)
    if len(text) > SHOWN_PATH_CHARACTERS:
        text = f"{text[:120]}...{text[-60:]} ({len(text):,} characters)"
    return repr(text)


def joined_problems(lines, limit: int = MAX_MESSAGE_CHARACTERS) -> str:
    """Problems one per line, each cut to 600 characters, as many as fit in about ``limit``
    characters (then how many more there are)."""
    lines = [ln if len(ln) <= 600 else ln[:580] + f"... ({len(ln):,} characters)" for ln in lines]
    out: list[str] = []
    size = 0
    for i, line in enumerate(lines):
        if out and size + len(line) > limit - 40:
            out.append(f"... and {len(lines) - i} more problem(s)")
            break
        out.append(line)
        size += len(line) + 1
    return "\n".join(out)


def read_input_file(path, label: str, max_bytes: int | None = None) -> bytes:
    """The bytes of an input file, or a :class:`DataFileError` starting with ``label`` and the
    (cut) file name saying why not: missing, a folder, a FIFO, a device or another non-regular
    file (refused before it is opened, so a FIFO never blocks), a name the system refuses (too
    long, a NUL character), unreadable (permissions, ``/proc/self/mem``), larger than
    ``max_bytes``. The one check of every file a scenario or a command line points to."""
    import os
    import stat as st
    where = f"{label} {shown_path(path)}"
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise DataFileError(f"{where} does not exist") from None
    except NotADirectoryError:
        raise DataFileError(f"{where} does not exist (a part of the path is not a folder)") from None
    except (OSError, ValueError) as exc:          # ValueError: a NUL character in the name
        reason = getattr(exc, "strerror", None) or "the name is not a usable file name"
        raise DataFileError(f"{where} cannot be read ({reason})") from None
    if st.S_ISDIR(info.st_mode):
        raise DataFileError(f"{where} is a folder, not a file")
    if not st.S_ISREG(info.st_mode):
        raise DataFileError(f"{where} is not a regular file (a FIFO, a device or a socket)")
    if max_bytes is not None and info.st_size > max_bytes:
        raise DataFileError(f"{where} is {info.st_size:,} bytes (allowed: at most {max_bytes:,})")
    try:
        flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
        fd = os.open(path, flags)
        with os.fdopen(fd, "rb") as fh:
            if not st.S_ISREG(os.fstat(fh.fileno()).st_mode):
                raise DataFileError(f"{where} is not a regular file")
            data = fh.read() if max_bytes is None else fh.read(max_bytes + 1)
    except OSError as exc:
        raise DataFileError(f"{where} cannot be read ({exc.strerror or exc})") from None
    if max_bytes is not None and len(data) > max_bytes:
        raise DataFileError(f"{where} grew past {max_bytes:,} bytes while it was read")
    return data


def decoded_text(data: bytes, where: str, expected: str) -> str:
    """``data`` decoded as UTF-8 (a leading byte-order mark dropped), or a :class:`DataFileError`
    naming the first bad byte, its line and ``expected`` (what the file should be)."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise DataFileError(f"{where}: is not UTF-8 text (byte 0x{data[exc.start]:02x} at line {line}, "
                            f"offset {exc.start}); {expected} is expected") from None
