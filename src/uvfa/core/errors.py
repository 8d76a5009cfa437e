"""Errors a stage reports as one line (no traceback)."""

from __future__ import annotations

from typing import Mapping


class UvfaError(Exception):
    """Base class: the message is meant for the user, as is."""


class ConfigError(UvfaError):
    """A param has a value the stage cannot use; the message names the param and what is allowed.

    ``ConfigError.of(param, detail)`` is the message ``"<param>: <detail>"`` with both parts kept (``param``,
    ``detail``; None for an error built from its message alone), so that a caller whose config holds the same
    setting under another name re-raises it under that name (:meth:`renamed`) rather than by rewriting text.
    """

    def __init__(self, message: str, *, param: str | None = None, detail: str | None = None):
        super().__init__(message)
        self.param, self.detail = param, detail

    @classmethod
    def of(cls, param: str, detail: str) -> ConfigError:
        """The error ``"<param>: <detail>"``."""
        return cls(f"{param}: {detail}", param=param, detail=detail)

    def renamed(self, names: Mapping[str, str]) -> ConfigError:
        """This error under the name ``names`` gives its param (itself when its param is not a key of ``names``)."""
        if self.param is None or self.param not in names:
            return self
        return ConfigError.of(names[self.param], self.detail)


class InputError(UvfaError):
    """An input file is missing, truncated or corrupt; the message names the file."""


class OutputError(UvfaError):
    """An output file cannot be written; the message names the file."""
