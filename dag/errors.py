"""Errors the runner reports to users as one line (never a traceback)."""

from __future__ import annotations


def show(value: object, limit: int = 40) -> str:
    """User data quoted for a one-line message: control characters escaped, at most `limit` characters."""
    text = str(value)
    cut = text[:limit]
    shown = "".join(c if c.isprintable() else repr(c)[1:-1] for c in cut)
    return f"'{shown}{'...' if len(text) > limit else ''}'"


def one_line(message: str) -> str:
    """A message folded onto one line (the last guard: messages should be one line already)."""
    return " ".join(part.strip() for part in str(message).splitlines() if part.strip())


class UserError(Exception):
    """A problem with the user's input; the CLI prints it as one line and exits with `code`."""

    code = 1

    def __init__(self, message: str, code: int | None = None) -> None:
        super().__init__(message)
        if code is not None:
            self.code = code


class SpecError(UserError):
    """An invalid pipelines.yaml or params.yaml: exit 2, nothing runs."""

    code = 2


class LockedError(UserError):
    """Another runner holds the workspace."""

    code = 3


class StageFailed(UserError):
    """One or more stages failed while running."""

    code = 1
