"""Errors meant for the user: the CLI prints them on one line and exits with code 2."""

from __future__ import annotations

__all__ = ["UserError", "format_validation_error"]


class UserError(Exception):
    """A mistake in the user's input (unknown name, malformed file, impossible value)."""


def format_validation_error(exc: Exception, *, source: str | None = None) -> str:
    """One line per problem of a pydantic ``ValidationError``: where, what, and what is allowed."""
    errors = getattr(exc, "errors", None)
    if errors is None:
        return f"{source}: {exc}" if source else str(exc)
    parts = []
    for err in errors():
        loc = ".".join(str(x) for x in err.get("loc", ())) or "(root)"
        parts.append(f"{loc}: {err.get('msg', 'invalid')}")
    prefix = f"{source}: " if source else ""
    return prefix + "; ".join(parts)
