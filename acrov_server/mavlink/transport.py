"""The endpoints' sockets and peers, with every input bounded (bytes per second, peers, connections).

Each endpoint runs on the MAVLink thread's event loop (never the control loop's, never the
web's). What a hostile sender can make it do is bounded:

- **bytes**: each peer has a byte budget (:class:`ByteBudget`, 16 kB/s, a 30th of it is a
  ground station's normal traffic) and each endpoint one more (48 kB/s); bytes over a peer's
  budget are dropped unparsed, and an endpoint over its own stops reading its socket for
  50 ms (the kernel drops what comes meanwhile; TCP pushes back on the sender);
- **peers**: at most :data:`MAX_PEERS` per UDP endpoint (a new one evicts first those that
  never sent a valid message, then unsigned ones; a peer that signed is never evicted for a
  stranger) and :data:`MAX_CONNECTIONS` TCP connections (more are closed at once);
- **output**: a TCP peer whose send buffer is over 64 kB gets no more stream messages until
  it reads (a stalled ground station cannot grow the server's memory); a UDP send that
  would block is dropped.

Garbage is skipped at C speed up to the next MAVLink start byte before the parser sees it.
"""

from __future__ import annotations

import asyncio
import logging
import socket
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from ..addresses import EndpointUrl
from .signing import SignedStreams, SigningParser

__all__ = ["ByteBudget", "Peer", "Endpoint", "UdpEndpoint", "TcpEndpoint", "open_endpoint", "MAX_PEERS",
           "MAX_CONNECTIONS", "PEER_BYTES_PER_S", "ENDPOINT_BYTES_PER_S", "Counters"]

log = logging.getLogger("acrov.mavlink")

MAX_PEERS = 8
MAX_CONNECTIONS = 4
PEER_BYTES_PER_S = 16 * 1024
ENDPOINT_BYTES_PER_S = 48 * 1024
_PAUSE_S = 0.05
_READS_PER_WAKE = 64  # datagrams read per wake-up before the loop runs anything else
_TCP_SEND_LIMIT = 64 * 1024
_STX = (b"\xfd", b"\xfe")


class ByteBudget:
    """A token bucket of bytes: ``rate`` per second, up to one second's worth saved."""

    def __init__(self, rate: float, *, clock: Callable[[], float] = time.monotonic) -> None:
        self.rate = rate
        self._clock = clock
        self._tokens = rate
        self._at = clock()

    def take(self, n: int) -> bool:
        now = self._clock()
        self._tokens = min(self.rate, self._tokens + (now - self._at) * self.rate)
        self._at = now
        if n > self._tokens:
            return False
        self._tokens -= n
        return True


@dataclass
class Counters:
    """What an endpoint dropped and why (GET /api/health shows them)."""

    bytes_in: int = 0
    bytes_parsed: int = 0
    messages_in: int = 0
    bad_data: int = 0
    dropped_over_budget: int = 0
    dropped_peers: int = 0
    dropped_out: int = 0
    unsigned_writes: int = 0
    bad_signatures: int = 0
    retried_commands: int = 0  # commands a station re-sent (COMMAND_LONG.confirmation > 0): an answer came late


_MAX_NOTICES = 256


@dataclass(eq=False)
class Peer:
    """One ground station (a UDP address or a TCP connection) and what the vehicle knows of it."""

    endpoint: "Endpoint"
    address: Any
    parser: SigningParser
    budget: ByteBudget
    last_heard: float
    valid: bool = False  # it has sent a valid MAVLink message
    signed: bool = False  # it has sent a message signed with the key
    system_id: int = 0
    component_id: int = 0
    lease_id: str | None = None
    notices: dict[str, float] = field(default_factory=dict)  # the last notice of each kind (monotonic)
    chunk_id: int = 0
    guided: bool = False  # the last mode asked was GUIDED (shown while the vehicle holds both axes)
    buttons: int = 0
    tasks: set[asyncio.Task[Any]] = field(default_factory=set)
    retried: dict[int, int] = field(default_factory=dict)  # command -> how many times it was re-sent
    introduced: bool = False  # it has been told ARMING_CHECK before its first HEARTBEAT (service._introduce)

    @property
    def name(self) -> str:
        where = self.address if isinstance(self.address, str) else ":".join(str(x) for x in self.address[:2])
        return f"mavlink {self.endpoint.url.kind} {where} sys {self.system_id}"

    @property
    def may_read(self) -> bool:
        """Streams and parameter reads go to this peer (see :attr:`Endpoint.reads_need_signing`)."""
        return self.signed or not self.endpoint.reads_need_signing

    def send(self, msg: Any) -> None:
        self.endpoint.send(self, self.parser.pack(msg))

    def notice_due(self, kind: str, every_s: float) -> bool:
        """Whether a rate-limited notice of ``kind`` may go to this peer now (and note that it did)."""
        now = time.monotonic()
        last = self.notices.get(kind)
        if last is not None and now - last < every_s:
            return False
        if len(self.notices) >= _MAX_NOTICES:  # refusals are keyed by their text: keep the newest only
            for old in sorted(self.notices, key=self.notices.__getitem__)[: _MAX_NOTICES // 2]:
                del self.notices[old]
        self.notices[kind] = now
        return True

    def note_retry(self, command: int) -> None:
        """``command`` came again with a higher ``confirmation`` (at most :data:`_MAX_NOTICES` commands kept)."""
        if command in self.retried or len(self.retried) < _MAX_NOTICES:
            self.retried[command] = self.retried.get(command, 0) + 1


Deliver = Callable[[Peer, bytes], None]


class Endpoint:
    """One ``--mavlink`` URL: its socket (bound when built, so a busy port fails ``acrov serve`` at once)."""

    def __init__(self, url: EndpointUrl, *, make_parser: Callable[[], SigningParser], public_reads: bool) -> None:
        self.url = url
        self.make_parser = make_parser
        self.public_reads = public_reads
        self.counters = Counters()
        self.budget = ByteBudget(ENDPOINT_BYTES_PER_S)
        self.peers: dict[Any, Peer] = {}
        self._deliver: Deliver | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self.on_forget: Callable[[Peer], None] | None = None

    @property
    def reads_need_signing(self) -> bool:
        """A listening endpoint on a non-loopback address streams to signed peers only (unless --public-reads)."""
        return self.url.listening and not self.url.loopback and not self.public_reads

    @property
    def local_address(self) -> tuple[str, int]:
        raise NotImplementedError

    def _new_peer(self, address: Any) -> Peer:
        return Peer(self, address, self.make_parser(), ByteBudget(PEER_BYTES_PER_S), time.monotonic())

    def _feed(self, peer: Peer, data: bytes, *, budgeted: bool = True) -> None:
        """Count, budget and skip garbage, then hand the bytes to the parser (through ``deliver``)."""
        self.counters.bytes_in += len(data)
        if budgeted and not peer.budget.take(len(data)):
            self.counters.dropped_over_budget += 1
            return
        if peer.parser.buf_len() == 0 and data[:1] not in _STX:
            starts = [i for i in (data.find(b"\xfd"), data.find(b"\xfe")) if i >= 0]
            self.counters.bad_data += 1
            if not starts:
                return
            data = data[min(starts):]
        assert self._deliver is not None
        self.counters.bytes_parsed += len(data)
        self._deliver(peer, data)

    async def start(self, loop: asyncio.AbstractEventLoop, deliver: Deliver) -> None:
        self._loop = loop
        self._deliver = deliver

    def send(self, peer: Peer, data: bytes) -> None:
        raise NotImplementedError

    def forget(self, peer: Peer) -> None:
        """Drop ``peer`` (idle, evicted or disconnected); its lease, if any, expires on its own (the
        ground-station failsafe must still see the silence)."""
        self.peers.pop(peer.address, None)
        if self.on_forget is not None:
            self.on_forget(peer)

    def close(self) -> None:
        raise NotImplementedError


class UdpEndpoint(Endpoint):
    """``udpin`` (ground stations send first) or ``udpout`` (one ground station at a fixed address)."""

    def __init__(self, url: EndpointUrl, **kwargs: Any) -> None:
        super().__init__(url, **kwargs)
        family = socket.AF_INET6 if ":" in url.host else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.target: Any = None
        try:
            if url.kind == "udpin":
                self.sock.bind((url.host, url.port))
            else:
                self.sock.bind(("::" if family == socket.AF_INET6 else "0.0.0.0", 0))
                self.target = socket.getaddrinfo(url.host, url.port, family, socket.SOCK_DGRAM)[0][4][:2]
        except OSError:
            self.sock.close()
            raise
        if self.target is not None:
            peer = self._new_peer(self.target)
            peer.valid = True  # the operator named it: it gets the streams from the start
            self.peers[self.target] = peer
        self._paused = False

    @property
    def local_address(self) -> tuple[str, int]:
        host, port = self.sock.getsockname()[:2]
        return str(host), int(port)

    async def start(self, loop: asyncio.AbstractEventLoop, deliver: Deliver) -> None:
        await super().start(loop, deliver)
        loop.add_reader(self.sock.fileno(), self._readable)

    def _readable(self) -> None:
        for _ in range(_READS_PER_WAKE):
            try:
                data, address = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # e.g. ECONNREFUSED from an ICMP port-unreachable after a udpout send
                continue
            address = address[:2]
            if not self.budget.take(len(data)):
                self.counters.dropped_over_budget += 1
                self._pause()
                return
            if self.target is not None and address != self.target:
                self.counters.dropped_peers += 1  # udpout: only the ground station named
                continue
            peer = self.peers.get(address) or self._admit(address)
            if peer is None:
                continue
            peer.last_heard = time.monotonic()
            self._feed(peer, data)

    def _admit(self, address: Any) -> Peer | None:
        if len(self.peers) >= MAX_PEERS:
            candidates = [p for p in self.peers.values() if not p.signed]
            if not candidates:
                self.counters.dropped_peers += 1
                return None
            victim = min(candidates, key=lambda p: (p.valid, p.last_heard))
            self.forget(victim)
            self.counters.dropped_peers += 1
        peer = self._new_peer(address)
        self.peers[address] = peer
        return peer

    def _pause(self) -> None:
        if self._paused or self._loop is None:
            return
        self._paused = True
        self._loop.remove_reader(self.sock.fileno())
        self._loop.call_later(_PAUSE_S, self._resume)

    def _resume(self) -> None:
        self._paused = False
        if self._loop is not None and self.sock.fileno() >= 0:
            self._loop.add_reader(self.sock.fileno(), self._readable)

    def send(self, peer: Peer, data: bytes) -> None:
        try:
            self.sock.sendto(data, peer.address)
        except (BlockingIOError, InterruptedError, OSError):
            self.counters.dropped_out += 1

    def close(self) -> None:
        if self._loop is not None and self.sock.fileno() >= 0:
            try:
                self._loop.remove_reader(self.sock.fileno())
            except (ValueError, RuntimeError):
                pass
        self.sock.close()


class TcpEndpoint(Endpoint):
    """``tcpin``: ground stations connect; each connection is one peer."""

    def __init__(self, url: EndpointUrl, **kwargs: Any) -> None:
        super().__init__(url, **kwargs)
        family = socket.AF_INET6 if ":" in url.host else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.sock.bind((url.host, url.port))
            self.sock.listen(MAX_CONNECTIONS)
        except OSError:
            self.sock.close()
            raise
        self.sock.setblocking(False)
        self._server: asyncio.base_events.Server | None = None
        self._writers: dict[Peer, asyncio.StreamWriter] = {}

    @property
    def local_address(self) -> tuple[str, int]:
        host, port = self.sock.getsockname()[:2]
        return str(host), int(port)

    async def start(self, loop: asyncio.AbstractEventLoop, deliver: Deliver) -> None:
        await super().start(loop, deliver)
        self._server = await asyncio.start_server(self._connected, sock=self.sock)

    async def _connected(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if len(self._writers) >= MAX_CONNECTIONS:
            self.counters.dropped_peers += 1
            writer.close()
            return
        address = writer.get_extra_info("peername") or ("?", 0)
        peer = self._new_peer(tuple(address[:2]))
        peer.valid = True  # it connected: the streams start at once (still only if it may read)
        self.peers[peer.address] = peer
        self._writers[peer] = writer
        try:
            while True:
                data = await reader.read(4096)
                if not data:
                    break
                peer.last_heard = time.monotonic()
                # Over a budget, read no more for now: TCP pushes back on the sender.
                while not (peer.budget.take(len(data)) and self.budget.take(len(data))):
                    self.counters.dropped_over_budget += 1
                    await asyncio.sleep(_PAUSE_S)
                self._feed(peer, data, budgeted=False)
        except (ConnectionError, OSError):
            pass
        finally:
            self._writers.pop(peer, None)
            self.forget(peer)
            writer.close()

    def send(self, peer: Peer, data: bytes) -> None:
        writer = self._writers.get(peer)
        if writer is None or writer.is_closing() or writer.transport.get_write_buffer_size() > _TCP_SEND_LIMIT:
            self.counters.dropped_out += 1
            return
        writer.write(data)

    def close(self) -> None:
        for writer in list(self._writers.values()):
            writer.close()
        if self._server is not None:
            self._server.close()
        self.sock.close()


def open_endpoint(url: EndpointUrl, *, streams: SignedStreams, key: bytes, system_id: int, component_id: int,
                  public_reads: bool) -> Endpoint:
    """Bind ``url``'s socket (raises OSError when it cannot)."""

    def make_parser() -> SigningParser:
        return SigningParser(key=key, streams=streams, system_id=system_id, component_id=component_id)

    cls = TcpEndpoint if url.kind == "tcpin" else UdpEndpoint
    return cls(url, make_parser=make_parser, public_reads=public_reads)
