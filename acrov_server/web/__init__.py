"""The web side: the FastAPI app, its routes, access rules, schemas, errors and the telemetry fan-out."""
