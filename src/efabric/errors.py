"""Errors that reach the user as one line naming the file, the item and the problem."""

from __future__ import annotations

from pathlib import Path


class EfabricError(Exception):
    """Base of every error the command line reports as one line with exit status 2 (or its
    `exit_status`)."""

    def __init__(self, problem: str, *, path: str | Path | None = None, item: str | None = None):
        self.problem = problem
        self.path = None if path is None else str(path)
        self.item = item
        super().__init__(self.message())

    def message(self) -> str:
        parts = [p for p in (self.path, self.item) if p]
        prefix = ": ".join(parts)
        return printable(f"{prefix}: {self.problem}" if prefix else self.problem)


def printable(text: str) -> str:
    """`text` with what UTF-8 cannot encode (lone surrogates standing for undecodable bytes of a
    damaged file) as backslash escapes, so every stream and log handler can write it."""
    return text.encode("utf-8", "backslashreplace").decode("utf-8")


class PatternError(EfabricError):
    """A cutting pattern, seam or mesh input is unusable."""


class MaterialError(EfabricError):
    """A material definition is invalid."""


class ConfigError(EfabricError):
    """A scene, project or job configuration is invalid."""


class SolverDivergence(EfabricError):
    """A solver produced non-finite values or failed to converge; names the step."""


class FormatError(EfabricError):
    """A binary or text file is truncated, foreign or from a newer format version."""


class ServiceError(EfabricError):
    """The efabric server refused a request (`status`: its HTTP status) or cannot be reached (None)."""

    def __init__(self, problem: str, *, status: int | None = None, path: str | Path | None = None,
                 item: str | None = None):
        self.status = status
        super().__init__(problem, path=path, item=item)


class CheckFailed(EfabricError):
    """A run finished and wrote its results, but its final state fails a check (exit status 3)."""

    exit_status = 3


def config_error(ex, path: str | Path | None = None) -> ConfigError:
    """The first error of a pydantic ValidationError as a ConfigError naming the dotted key."""
    first = ex.errors()[0]
    where = ".".join(str(p) for p in first["loc"]) or "(top level)"
    return ConfigError(first["msg"], path=path, item=where)
