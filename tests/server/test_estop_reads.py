"""Issue 27: E-STOP is read-your-writes (every read after its answer shows the latch)."""

from __future__ import annotations

from acrov_client import AcrovClient


def test_every_read_after_an_estop_answer_shows_the_latch_during_a_running_plan(client: AcrovClient) -> None:
    lagging: list[tuple[int, str]] = []
    for i in range(50):
        client.rearm()
        client.start_trajectory("scenario")
        assert client.mode().active == "trajectory"
        answer = client.estop()
        assert answer.active == "estop" and not answer.armed
        mode = client.mode()
        state = client.state()
        if mode.active != "estop" or mode.armed:
            lagging.append((i, f"mode {mode.active} armed={mode.armed}"))
        if state["mode"]["active"] != "estop" or state["armed"]:
            lagging.append((i, f"state {state['mode']['active']} armed={state['armed']}"))
    client.rearm()
    assert lagging == []


def test_edits_made_during_the_latch_are_listed_by_the_rearm(client: AcrovClient) -> None:
    import httpx

    from .conftest import TOKEN

    auth = {"Authorization": f"Bearer {TOKEN}"}
    client.estop()
    current = client.controllers()
    name = next(c.name for c in current.controllers if c.active)
    gain = next(iter(next(c for c in current.controllers if c.active).current))
    value = next(c for c in current.controllers if c.active).current[gain]
    verdict = client.patch_gains({gain: value * 1.01})
    assert verdict.ok
    other = next(c.name for c in current.controllers if not c.active)
    client.switch_controller(other)
    rearm = httpx.put(f"{client.base_url}/api/mode", json={"active": "manual"}, headers=auth).json()
    assert rearm["armed"] is True
    assert [e.split(":")[0].split(" ")[0] for e in rearm["changed_while_latched"]] == [name, "controller"]
    assert other in rearm["changed_while_latched"][1]
    client.estop()  # a new latch without edits: the re-arm lists nothing
    again = httpx.put(f"{client.base_url}/api/mode", json={"active": "manual"}, headers=auth).json()
    assert again["changed_while_latched"] == []
    client.switch_controller(name)


def test_after_an_unclean_stop_the_server_starts_disarmed_and_says_why(make_server, tmp_path) -> None:
    import json

    running = tmp_path / ".running"
    running.mkdir()
    dead_pid = 4_194_000  # above Linux's default pid_max: no such process
    (running / f"{dead_pid}.json").write_text(json.dumps({"pid": dead_pid, "instance_id": "x", "started_unix": 0}))
    server = make_server()
    with AcrovClient(server.url) as c:
        assert c.mode().armed is False
        alert = next(a for a in c.active_alerts() if a.code == "unclean_stop")
        assert str(dead_pid) in alert.message and "disarmed" in alert.message
    assert sorted(p.name for p in running.iterdir()) == [f"{__import__('os').getpid()}.json"]
    server.stop()
    assert list(running.iterdir()) == []  # a clean stop leaves no marker
    clean = make_server()  # and the next server starts armed, without the alert
    with AcrovClient(clean.url) as c:
        assert c.mode().armed is True and not any(a.code == "unclean_stop" for a in c.active_alerts())
