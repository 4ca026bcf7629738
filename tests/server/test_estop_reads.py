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
    assert lagging == []
