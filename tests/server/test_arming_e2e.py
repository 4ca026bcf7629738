"""Arming, the e-stop latch, the re-arm and the lease over HTTP, as a pilot's client meets them."""

from __future__ import annotations

import pytest

from acrov_client import AcrovClient, ApiError

from .conftest import TOKEN, wait_for


def test_disarm_zeroes_the_thrust_and_arm_brings_it_back(client: AcrovClient) -> None:
    client.setpoint(depth_m=0.3)
    wait_for(client, lambda f: abs(f["thrust_n"][4]) > 0.05)
    assert client.disarm().armed is False
    frame = wait_for(client, lambda f: not f["armed"])
    later = wait_for(client, lambda f: f["seq"] > frame["seq"] + 3)
    assert later["thrust_n"] == [0.0] * 6 and later["mode"]["active"] == "auto"
    assert client.health().armed is False and client.config().armed is False
    with pytest.raises(ApiError) as refused:
        client.start_trajectory("scenario")
    assert refused.value.status == 409 and refused.value.code == "not_armed"
    assert client.arm().armed
    wait_for(client, lambda f: f["armed"] and abs(f["thrust_n"][4]) > 0.05)


def test_reset_is_refused_during_an_estop_and_changes_nothing(client: AcrovClient) -> None:
    client.estop()
    wait_for(client, lambda f: f["mode"]["active"] == "estop")
    with pytest.raises(ApiError) as refused:
        client.reset_sim(trajectory_id="scenario")
    assert refused.value.status == 409 and refused.value.code == "estop_latched"
    with pytest.raises(ApiError) as arm:
        client.arm()
    assert arm.value.code == "estop_latched"
    frame = wait_for(client, lambda f: True)
    assert frame["mode"]["active"] == "estop" and not frame["armed"] and frame["thrust_n"] == [0.0] * 6
    client.rearm()


def test_a_stick_held_over_the_estop_does_not_act_after_the_rearm(client: AcrovClient) -> None:
    client.estop()
    out = client.manual(heave=1.0)
    assert not out.applied and out.ignored_because == "estop_latched"
    assert client.rearm().armed
    held = client.manual(heave=1.0)
    assert not held.applied and held.ignored_because == "waiting_for_neutral"
    frame = wait_for(client, lambda f: f["mode"]["active"] == "manual")
    later = wait_for(client, lambda f: f["seq"] > frame["seq"] + 3)
    assert later["thrust_n"][4:] == [0.0, 0.0]
    assert client.manual().applied
    assert client.manual(heave=0.5).applied
    wait_for(client, lambda f: f["thrust_n"][4] == pytest.approx(0.55))


def test_a_lease_resumes_with_its_id_and_the_same_name_without_it_needs_force(shared) -> None:
    with AcrovClient(shared.url, token=TOKEN) as a, AcrovClient(shared.url, token=TOKEN) as b:
        first = a.acquire_lease("console")
        again = a.acquire_lease("console")  # a reload: it sends the id it held in X-Lease
        assert again.resumed and again.lease_id == first.lease_id
        with pytest.raises(ApiError) as refused:
            b.acquire_lease("console")  # the same name, without the id
        assert refused.value.status == 409 and refused.value.code == "lease_held"
        with pytest.raises(ApiError) as blocked:
            b.setpoint(depth_m=0.2)
        assert blocked.value.code == "lease_required"
        frame = wait_for(b, lambda f: f["lease"] is not None)
        assert frame["lease"]["client"] == "console" and "lease_id" not in frame["lease"]
        assert b.acquire_lease("console", force=True).lease_id != first.lease_id
        b.release_lease()


def test_the_validator_warns_when_the_depth_loop_has_no_authority(client: AcrovClient) -> None:
    verdict = client.validate_gains({"depth_kp": 0.0001, "depth_ki": 1e-300, "depth_kd": 0})
    assert any("authority" in w and "floats up" in w for w in verdict.warnings), verdict.warnings


def test_health_and_frames_carry_the_instance(client: AcrovClient) -> None:
    health = client.health()
    frame = client.frame()
    assert health.instance_id == frame.instance_id and len(frame.instance_id) >= 8
    assert client.reset_sim().run_id != health.run_id  # a reset renews the run, not the instance
    assert client.health().instance_id == health.instance_id
