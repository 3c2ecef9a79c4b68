"""Exception types of qcdos.

Every error raised for bad input is a :class:`ValueError` subclass, so callers
that already guard numerical code with ``except ValueError`` keep working.
"""

from __future__ import annotations

__all__ = ["QcdosError", "ConfigError", "PacketError", "AgentStateError", "DesignError"]


class QcdosError(Exception):
    """Base class of all qcdos errors."""


class ConfigError(QcdosError, ValueError):
    """A configuration field is invalid.

    Parameters
    ----------
    field : str
        Name of the offending field (``"A"``, ``"gamma1"``, ``"laplacian"``...).
    message : str
        What was expected and what was given.
    source : str, optional
        File the field came from (TOML configs), if any.
    """

    def __init__(self, field: str, message: str, source: str | None = None):
        self.field = field
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field}: {message}")


class PacketError(QcdosError, ValueError):
    """A packet was rejected; ``status`` names the failed check (e.g. ``"packet_bad_crc"``)."""

    def __init__(self, message: str, status: str = ""):
        self.status = status
        super().__init__(message)


class AgentStateError(QcdosError, ValueError):
    """A firmware object was used out of order or with a refused argument; ``status`` names why."""

    def __init__(self, message: str, status: str = ""):
        self.status = status
        super().__init__(message)


class DesignError(QcdosError, ValueError):
    """The paper's design conditions cannot be met; ``assumption`` names the failing one."""

    def __init__(self, assumption: str, message: str):
        self.assumption = assumption
        super().__init__(f"{assumption}: {message}")
