"""Hostile-load benchmark (not a test): does the control loop keep its period while the web is attacked?

Starts ``acrov serve --rate 10`` in a subprocess on loopback, uploads one 100 000-point
trajectory (with the token), arms the vehicle (auto depth 0.3 m, so that it flies with thrust),
waits for a warm-up, then attacks it for ``--seconds`` from three attacker processes (asyncio,
httpx, websockets and raw sockets; 127.0.0.1 only):

- big bodies without the token: PUT /api/setpoint and POST /api/trajectories with 20-50 MB,
  with a Content-Length and chunked (expected: 401 or 413 quickly, connection closed);
- big GETs: several clients GET /api/trajectories/{id} of the 100 000-point trajectory in a loop;
- a validation flood: several clients POST /api/controller/gains/validate with random gains;
- slow connections: partial headers a byte every 2 s, and complete headers with a Content-Length
  whose body trickles a byte every 2 s (without the token to /api/setpoint, with it to
  /api/trajectories);
- 50 stalled WebSocket clients (handshake, then never read) and 50 reading ones.

With ``--doors all`` the server also serves the live Foxglove topics (``--foxglove-port 0``) and a
MAVLink endpoint (``--mavlink udpin:127.0.0.1:0``), their ports read from what it prints at start,
and three more attacker processes knock on those doors:

- Foxglove clients (subprotocol ``foxglove.sdk.v1``): 50 stalled ones (raw sockets with a 4 kB
  receive buffer: handshake, read the advertisement, send a subscribe frame masked here for every
  channel, then stop reading, so that the kernel's window closes and the SDK's sends stall) and
  20 that read everything (websockets), counting the periods missing from ``/vehicle/state``;
- Foxglove abuse: a connect / subscribe / first message / close-or-abort churn from 5 clients,
  garbage (random bytes, HTTP without upgrade, the wrong or no subprotocol, a frame header claiming
  2^62 bytes, a 20 MB text frame, bursts of invalid messages) and one client flooding 1-byte frames
  that are not JSON;
- MAVLink: ``benchmarks/mavlink_flood.py``'s attacker (random 60 kB datagrams, unsigned
  COMMAND_LONGs, wrong-key signatures, from 16 source ports) as fast as it sends.

Halfway through, a newcomer checks that each door still serves (the first ``/vehicle/state``
message; a HEARTBEAT back for unsigned HEARTBEATs); the MAVLink endpoint's counters come from
``/api/health``, the kernel's drops at its socket from ``/proc/net/udp``. The default (``--doors
web``) is the attack above alone, comparable with the figures before.

Meanwhile this (measuring) process sends an E-STOP every 5 s after a warm-up, re-arming the
vehicle before each so that the transition to zero thrust is real. A 503 with Retry-After
from the server is counted and backed off from, not treated as an error. Reports:

- periods run / due: ``steps`` of GET /api/health at the start and end of the attack window,
  against the window's wall time / the wall-clock period;
- tick gaps (time between period starts), p99 and max: the server's ``gap_p99_ms`` /
  ``gap_max_ms`` over the window, or, if it has none, from the ``wall`` stamps of consecutive
  telemetry frames seen by a dedicated 50 Hz reader here (the source is printed); the targets
  bound how much longer than the period they are (a 10 Hz gap is 100 ms when all is well);
- E-STOP latency inside the loop (the server's ``estop_latency_ms`` after each E-STOP) and end to
  end (just before POST /api/estop to the first frame with ``mode.active == "estop"`` on a
  dedicated reader here), max and median;
- the server's RSS (its process tree, from /proc) before and after the attack, the load average
  and CPU count, PASS/FAIL per target, what the attackers did and were answered, and the size of
  the server's log with its warnings and errors counted by logger.

Run: ``.venv/bin/python -m benchmarks.hostile_load [--seconds 30] [--doors web|all|slots] [--json]``
(about the attack time plus 15 s). Exit code 0 after printing whatever the figures; 2 when the set-up fails.

The package: :mod:`.common` (constants, statistics, the server under test), :mod:`.attackers`
(the attacker families and their processes), :mod:`.slots` (the slot-exhaustion families of
issue 27, from 127.0.0.2 while the pilot is 127.0.0.1), :mod:`.measure` (readers, E-STOPs,
figures), :mod:`.report` (targets, the printed report), :mod:`.cli` (the command line).
"""

from __future__ import annotations

from .attackers import attack_foxglove_junk_flood, mavlink_flood
from .cli import main, run
from .common import TOKEN, Budget, SetupError, start_server, stop_server

__all__ = ["main", "run", "TOKEN", "Budget", "SetupError", "start_server", "stop_server",
           "attack_foxglove_junk_flood", "mavlink_flood"]
