"""acrov_client: the headless client of the AC-ROV operator server (httpx + websockets)."""

from .client import AcrovClient, ApiError, LeaseKeeper

__all__ = ["AcrovClient", "ApiError", "LeaseKeeper"]
