"""The single ``acrov`` entry point: the core's subcommands plus ``serve``."""

from __future__ import annotations

from typing import Sequence

from acrov_core.cli import main as core_main

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    extra = []
    try:
        from .serve_cli import add_subparsers as add_serve  # the operator server's `serve`
    except ModuleNotFoundError as exc:  # pragma: no cover - only while the server is being built
        if exc.name != "acrov_server.serve_cli":
            raise
    else:
        extra.append(add_serve)
        from .emulator.cli import add_subparsers as add_emulate  # the vehicle side of the hardware link

        extra.append(add_emulate)
        from .doctor import add_subparsers as add_doctor  # acrov doctor: a field install's checks
        from .media.cli import add_subparsers as add_camera_test  # the test camera
        from .service_unit import add_subparsers as add_service  # acrov service install: the systemd unit

        extra += [add_doctor, add_service, add_camera_test]
    return core_main(argv, extra=extra)


if __name__ == "__main__":
    raise SystemExit(main())
