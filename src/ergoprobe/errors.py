"""Exceptions raised by ergoprobe for bad user input.

The command line turns :class:`ConfigError` into a one-line message and exit status 2.
"""

from __future__ import annotations


class ConfigError(ValueError):
    """Invalid configuration or input, with the source, the key and what is allowed.

    Parameters
    ----------
    message
        What is wrong and what is allowed.
    source
        The file (or ``"argument"``) the bad value came from, if any.
    key
        The dotted key path of the bad value, if any.
    """

    def __init__(self, message: str, *, source: str | None = None, key: str | None = None):
        self.source = source
        self.key = key
        self.message = message
        where = ""
        if source:
            where += f"{source}: "
        if key:
            where += f"'{key}': "
        super().__init__(where + message)
