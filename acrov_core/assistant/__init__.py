"""The operator assistant's compositions of the core's tools (above identification and analysis).

:mod:`.retune`: identify a plant from a recording, design gains on it, validate and compare them.
"""

__all__: list[str] = []
