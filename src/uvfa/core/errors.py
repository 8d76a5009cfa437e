"""Errors a stage reports as one line (no traceback)."""


class UvfaError(Exception):
    """Base class: the message is meant for the user, as is."""


class ConfigError(UvfaError):
    """A param has a value the stage cannot use; the message names the param and what is allowed."""


class InputError(UvfaError):
    """An input file is missing, truncated or corrupt; the message names the file."""


class OutputError(UvfaError):
    """An output file cannot be written; the message names the file."""
