"""The pilot token: what an ``Authorization`` header must carry (the lease is :mod:`acrov_server.control.lease`)."""

from __future__ import annotations

import hmac

__all__ = ["token_matches", "bearer_token"]


def bearer_token(authorization: str | None) -> str | None:
    """The token of an ``Authorization: Bearer <token>`` header, exactly as sent (nothing stripped), or None."""
    if not authorization:
        return None
    scheme, _, value = authorization.partition(" ")
    return value if scheme.lower() == "bearer" else None


def token_matches(authorization: str | None, token: str) -> bool:
    """Whether an ``Authorization`` header carries ``Bearer <token>``, byte for byte (constant-time compare).

    Header values arrive decoded as latin-1 (ASGI), so encoding them back gives the bytes sent.
    """
    value = bearer_token(authorization)
    if value is None:
        return False
    try:
        presented = value.encode("latin-1")
    except UnicodeEncodeError:  # not from a header: a WebSocket message's token; compare its UTF-8
        presented = value.encode()
    return hmac.compare_digest(presented, token.encode())
