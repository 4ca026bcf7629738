"""The pilot token: what an ``Authorization`` header must carry (the lease is :mod:`acrov_server.control.lease`)."""

from __future__ import annotations

import hmac

__all__ = ["token_matches", "bearer_token"]


def bearer_token(authorization: str | None) -> str | None:
    """The token of an ``Authorization: Bearer <token>`` header, or None."""
    if not authorization:
        return None
    scheme, _, value = authorization.partition(" ")
    return value.strip() if scheme.lower() == "bearer" else None


def token_matches(authorization: str | None, token: str) -> bool:
    """Whether an ``Authorization`` header carries ``Bearer <token>`` (constant-time compare)."""
    value = bearer_token(authorization)
    return value is not None and hmac.compare_digest(value.encode(), token.encode())
