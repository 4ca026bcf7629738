"""Errors meant for the user, and the one way a pydantic validation error is put into words.

The CLI prints a :class:`UserError` on one line and exits with code 2; the server answers 422
with the same sentences. Every message about a pydantic error is built here, from one error
dict of ``ValidationError.errors()``:

- :func:`error_message`: the rule (``"Input should be greater than 0"``), without the
  ``"Value error, "`` that pydantic puts before a validator's own message;
- :func:`error_location`: where (``"points.3.t_s"``, or ``"points[3].t_s"`` with ``indexed``);
- :func:`describe_error`: both, as ``"where: rule"``; :func:`describe_errors` one per problem;
- :func:`format_validation_error`: every problem on one line, after the file's name.

The input is never echoed: it may be NaN, bytes or megabytes.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping, Protocol, Sequence

__all__ = [
    "UserError",
    "error_message",
    "error_location",
    "describe_error",
    "describe_errors",
    "format_validation_error",
]

#: What pydantic writes before the message of a ``ValueError`` raised in a validator.
VALUE_ERROR_PREFIX = "Value error, "

#: The location of a problem of the whole object (pydantic's empty ``loc``).
ROOT = "(root)"


class ValidationErrorLike(Protocol):
    """What is read of a pydantic ``ValidationError`` (FastAPI's ``RequestValidationError`` too)."""

    def errors(self) -> Sequence[Mapping[str, Any]]: ...


class UserError(Exception):
    """A mistake in the user's input (unknown name, malformed file, impossible value)."""


def error_message(err: Mapping[str, Any], *, lowercase: bool = False) -> str:
    """The rule that one pydantic error states.

    Parameters
    ----------
    err : mapping
        One item of ``ValidationError.errors()``.
    lowercase : bool
        Lower-case the first letter, for a rule that follows other words in a sentence.

    Returns
    -------
    str
        pydantic's ``msg`` without its ``"Value error, "`` prefix (the prefix names Python's
        exception class, which means nothing to the user); ``"invalid"`` when there is none.
    """
    msg = str(err.get("msg", "invalid")).removeprefix(VALUE_ERROR_PREFIX) or "invalid"
    return msg[0].lower() + msg[1:] if lowercase else msg


def error_location(loc: Iterable[object], *, indexed: bool = False, default: str = ROOT) -> str:
    """Where a problem is, from a pydantic ``loc``.

    Parameters
    ----------
    loc : iterable
        The path of the field, e.g. ``("points", 3, "t_s")``.
    indexed : bool
        Write list indices in brackets (``points[3].t_s``) instead of as parts (``points.3.t_s``).
    default : str
        The text for an empty path (a problem of the whole object).

    Returns
    -------
    str
        The dotted path, or ``default``.
    """
    out = ""
    for part in loc:
        if indexed and isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or default


def describe_error(err: Mapping[str, Any], *, prefix: str = "", indexed: bool = False, default: str = ROOT) -> str:
    """``"<prefix><where>: <rule>"`` for one pydantic error (see :func:`error_location`)."""
    where = error_location(err.get("loc", ()), indexed=indexed, default=default)
    return f"{prefix}{where}: {error_message(err)}"


def describe_errors(exc: ValidationErrorLike, *, prefix: str = "", indexed: bool = False, default: str = ROOT) -> list[str]:
    """:func:`describe_error` of every problem of a pydantic ``ValidationError``, in pydantic's order."""
    return [describe_error(err, prefix=prefix, indexed=indexed, default=default) for err in exc.errors()]


def format_validation_error(exc: Exception, *, source: str | None = None) -> str:
    """Every problem of a pydantic ``ValidationError`` on one line, ``"; "`` between them.

    Parameters
    ----------
    exc : Exception
        A ``ValidationError``; any other exception is shown as its text.
    source : str, optional
        What was being read (a file's path), written first.

    Returns
    -------
    str
        ``"<source>: <where>: <rule>; <where>: <rule>"``.
    """
    prefix = f"{source}: " if source else ""
    errors = getattr(exc, "errors", None)
    if not callable(errors):
        return prefix + str(exc)
    return prefix + "; ".join(describe_error(err) for err in errors())
