"""Errors the runner reports to users as one line (never a traceback)."""

from __future__ import annotations


def printable(text: object) -> str:
    """`text` with newlines and other unprintable characters escaped (`\\n`, `\\x00`), so it stays one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))


def show(value: object, limit: int = 40) -> str:
    """User data quoted for a one-line message: control characters escaped, at most `limit` characters."""
    text = str(value)
    return f"'{printable(text[:limit])}{'...' if len(text) > limit else ''}'"


class InputError(ValueError):
    """Bad input found by a reader; its message (file, line or field) is kept on one line whatever it quotes."""

    user_facing = True

    def __init__(self, message: object = "") -> None:
        super().__init__(printable(message))


def one_line(message: str) -> str:
    """A message folded onto one line (the last guard: messages should be one line already)."""
    return " ".join(part.strip() for part in str(message).splitlines() if part.strip())


class UserError(Exception):
    """A problem with the user's input; the CLI prints it as one line and exits with `code`."""

    code = 1

    def __init__(self, message: str, code: int | None = None) -> None:
        super().__init__(printable(message))
        if code is not None:
            self.code = code


class SpecError(UserError):
    """An invalid pipelines.yaml or params.yaml: exit 2, nothing runs."""

    code = 2


class LockedError(UserError):
    """Another runner holds the workspace."""

    code = 3


class ExecutorLost(UserError):
    """The executor's cluster went away mid-run: running items are stopped, finished ones kept."""

    code = 1


class StageFailed(UserError):
    """One or more stages failed while running."""

    code = 1
