"""acrov_server: the operator server (orchestration only; the physics and control live in acrov_core)."""
