"""Issue 27: a signed MAVLink packet over a minute in the future is refused and moves no replay window."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from acrov_server.mavlink.signing import SignedStreams, SigningParser, signing_key, signing_timestamp

KEY = signing_key("signing-test-token-0123")
SECOND = 100_000  # signing clock units per second


def packet(timestamp: int, *, key: bytes = KEY) -> bytes:
    station = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    station.signing.secret_key = key
    station.signing.sign_outgoing = True
    station.signing.link_id = 1
    station.signing.timestamp = timestamp - 1  # pymavlink adds one per packet
    buf: bytes = station.heartbeat_encode(6, 8, 0, 0, 0).pack(station)
    return buf


def signed(parser: SigningParser, buf: bytes) -> bool:
    msgs = parser.parse_buffer(buf) or []
    assert len(msgs) == 1
    return bool(getattr(msgs[0], "_signed", False))


def test_a_far_future_timestamp_is_refused_and_later_genuine_packets_are_not_replays() -> None:
    streams = SignedStreams()
    parser = SigningParser(key=KEY, streams=streams, system_id=1, component_id=1)
    now = signing_timestamp()
    assert signed(parser, packet(now))
    window = dict(streams.timestamps)
    clock = parser.signing.timestamp
    assert not signed(parser, packet(now + 10**7 * SECOND))  # 10^7 s ahead
    assert not signed(parser, packet(now + 61 * SECOND))  # just over a minute
    assert streams.timestamps == window and parser.signing.timestamp == clock  # nothing moved
    assert signed(parser, packet(now + 1 * SECOND))  # the station's next genuine packet
    assert signed(parser, packet(now + 59 * SECOND))  # within the minute: accepted
    assert not signed(parser, packet(now + 59 * SECOND))  # and a replay of it refused


def test_a_wrong_key_and_a_replay_are_still_refused() -> None:
    parser = SigningParser(key=KEY, streams=SignedStreams(), system_id=1, component_id=1)
    now = signing_timestamp()
    assert not signed(parser, packet(now, key=b"k" * 32))
    assert signed(parser, packet(now))
    assert not signed(parser, packet(now))
