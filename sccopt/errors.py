"""Exception types raised by sccopt.

Every error raised for bad user input is a :class:`SccoptInputError` (a ``ValueError``) whose
message names the field, the offending value and what is allowed, so that the CLI can print it
as one line.
"""


class SccoptError(Exception):
    """Base class of all sccopt errors."""


class SccoptInputError(SccoptError, ValueError):
    """Bad input: a field has a value that is not allowed.

    The message names the field, the value and what is allowed.
    """


class WeatherFileError(SccoptInputError):
    """A weather file is missing, unreadable or incomplete (NaN values, missing hours)."""


class ProblemFileError(SccoptInputError):
    """A problem file (TOML) has a missing, unknown, mistyped or out-of-range key."""
