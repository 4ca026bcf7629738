"""``acrov camera-test``: the test camera (MJPEG over HTTP, MPEG-TS over UDP) with stamped frames."""

from __future__ import annotations

import argparse
import time

from acrov_core.errors import UserError

__all__ = ["add_subparsers"]


def _cmd_camera_test(args: argparse.Namespace) -> int:
    from .test_camera import TestCamera

    if args.udp is not None and not args.udp.startswith("udp://"):
        raise UserError(f"--udp must be udp://HOST:PORT, got {args.udp!r}")
    w, _, h = args.size.partition("x")
    if not (w.isdigit() and h.isdigit()):
        raise UserError(f"--size must be WIDTHxHEIGHT in pixels (e.g. 1280x720), got {args.size!r}")
    try:
        camera = TestCamera(width=int(w), height=int(h), fps=args.fps, host=args.host, http_port=args.port,
                            udp_url=args.udp)
    except (ValueError, OSError) as exc:
        raise UserError(f"camera-test: {exc}") from None
    print(f"test camera {w}x{h} at {args.fps:g} fps: MJPEG http://{args.host}:{camera.http_port}/stream"
          + (f", MPEG-TS {args.udp}" if args.udp else ""), flush=True)
    try:
        while args.seconds is None or time.time() - camera.start_unix_s < args.seconds:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        camera.close()
    print(f"{camera.frames} frames", flush=True)
    return 0


def add_subparsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("camera-test", help="a test camera: stamped frames as MJPEG over HTTP and MPEG-TS over UDP",
                       description="Each frame has its number and capture time drawn in it (a bar code and text) "
                                   "and in its metadata (MJPEG headers X-Frame-Number, X-Capture-Time; the TS "
                                   "PTS), to measure a recording's synchronisation, loss and latency.")
    p.add_argument("--host", default="127.0.0.1", help="MJPEG bind address (loop-back by default)")
    p.add_argument("--port", type=int, default=8090, help="MJPEG port (0: any free one)")
    p.add_argument("--udp", default=None, metavar="udp://HOST:PORT", help="also send MPEG-TS (MPEG-2) there")
    p.add_argument("--size", default="640x360", metavar="WxH", help="frame size (default 640x360)")
    p.add_argument("--fps", type=float, default=15.0, help="frames per second (default 15)")
    p.add_argument("--seconds", type=float, default=None, help="stop after this long (default: until Ctrl-C)")
    p.set_defaults(func=_cmd_camera_test)
