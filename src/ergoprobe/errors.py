"""Exceptions raised by ergoprobe for bad user input.

The command line turns :class:`ConfigError` into a one-line message and exit status 2.
"""

from __future__ import annotations

#: Longest message a :class:`ConfigError` prints (a longer one is cut, never echoed whole).
MAX_MESSAGE = 400


class ConfigError(ValueError):
    """Invalid configuration or input, with the source, the key and what is allowed.

    The message is always one line of at most :data:`MAX_MESSAGE` characters.

    Parameters
    ----------
    message
        What is wrong and what is allowed.
    source
        The file (or ``"argument"``) the bad value came from, if any.
    key
        The dotted key path of the bad value, if any.
    line
        The 1-based line of the file where the parser knows it.
    """

    def __init__(self, message: str, *, source: str | None = None, key: str | None = None, line: int | None = None):
        if source is not None and len(source) > 120:  # a path made of a huge value
            source = source[:60] + "..." + source[-50:]
        self.source = source
        self.key = key
        self.line = line
        self.message = " ".join(str(message)[: 2 * MAX_MESSAGE].split())
        where = ""
        if source:
            where += f"{source}, line {line}: " if line is not None else f"{source}: "
        if key:
            where += f"'{key}': "
        text = where + self.message
        if len(text) > MAX_MESSAGE:
            text = text[: MAX_MESSAGE - 3] + "..."
        super().__init__(text)


class OutputError(ConfigError):
    """A result could not be written (disk full, read-only file system, no permission, a
    path that is not a directory); the files written before are left as they were."""
