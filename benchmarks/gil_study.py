"""Why big inputs are parsed in a worker process: what a JSON parse does to a thread that wants to run.

A "loop" thread wakes every millisecond and records how late it woke; meanwhile the main
thread (or a worker process) parses a JSON body of the size of the largest upload the
server accepts (16 MB, about 330 000 trajectory points). Printed: the parse time, and the
loop thread's worst lateness with the parse in a thread of the same process, then in a
worker process. Not a test: the figures depend on the machine.

Run: ``.venv/bin/python benchmarks/gil_study.py``
"""

from __future__ import annotations

import json
import multiprocessing
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor


def body(target_bytes: int = 16 * 1024 * 1024) -> bytes:
    point = {"t_s": 1234.5678901234, "depth_m": 0.123456789012, "pitch_rad": -0.0123456789012}
    one = len(json.dumps(point)) + 2
    points = [dict(point, t_s=float(i)) for i in range(target_bytes // one)]
    return json.dumps({"name": "big", "points": points}).encode()


def parse(data: bytes) -> int:
    return len(json.loads(data)["points"])


class Ticker:
    """A thread that sleeps 1 ms at a time and keeps its worst lateness."""

    def __init__(self) -> None:
        self.worst_s = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            due = time.perf_counter() + 0.001
            time.sleep(0.001)
            self.worst_s = max(self.worst_s, time.perf_counter() - due)

    def __enter__(self) -> "Ticker":
        self._thread.start()
        time.sleep(0.05)
        self.worst_s = 0.0
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


def main() -> int:
    data = body()
    t0 = time.perf_counter()
    n = parse(data)
    alone = time.perf_counter() - t0
    print(f"JSON body: {len(data) / 1e6:.1f} MB, {n} points; json.loads alone: {alone * 1e3:.0f} ms")
    with Ticker() as ticker:
        threading.Thread(target=parse, args=(data,)).start()
        time.sleep(alone * 3 + 0.2)
    print(f"parse in a thread of this process:  the 1 ms loop thread woke up to {ticker.worst_s * 1e3:.0f} ms late")
    ctx = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(1, mp_context=ctx) as pool:
        pool.submit(parse, b'{"points": []}').result()  # the worker is up
        with Ticker() as ticker:
            pool.submit(parse, data).result()
    print(f"parse in a worker process:          the 1 ms loop thread woke up to {ticker.worst_s * 1e3:.0f} ms late "
          "(the body is pickled to the worker: a copy, not a parse)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
