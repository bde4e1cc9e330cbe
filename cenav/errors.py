"""User-facing errors: bad input at an edge (CLI, config file, API) raises one of these.

The CLI prints `error: <message>` on one line and exits with status 2; the API maps them to
HTTP 422 with the message. The message names the offending field or value.
"""

from __future__ import annotations

__all__ = ["CENavError", "ConfigError", "NotBuiltError"]


class CENavError(Exception):
    """Base class of errors caused by what the user asked for, not by a bug."""


class ConfigError(CENavError, ValueError):
    """A parameter, profile, world file, dataset or checkpoint is invalid."""


class NotBuiltError(CENavError):
    """A requested capability needs an artefact that does not exist yet (e.g. no expert)."""
