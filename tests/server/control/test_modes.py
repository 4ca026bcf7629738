"""The mode state machine, transition by transition (the table in acrov_server.control.modes)."""

import pytest

from acrov_server.control.modes import Active, Mode, ModeConflict, ModeMachine, ModeRequestError, axes_driven


def machine(mode: Mode | None = None) -> ModeMachine:
    m = ModeMachine()
    if mode is not None:
        m.mode = mode
    return m


def test_starts_manual_with_no_axis_driven():
    m = machine()
    assert m.mode == Mode(Active.manual, False, False)
    assert axes_driven(m.mode) == (False, False)


def test_axes_engage_independently_and_disengaging_both_is_manual():
    m = machine()
    assert m.put(auto_depth=True) == Mode(Active.auto, True, False)
    assert m.put(auto_pitch=True) == Mode(Active.auto, True, True)
    assert m.put(auto_depth=False) == Mode(Active.auto, False, True)
    assert m.put(auto_pitch=False) == Mode(Active.manual, False, False)


def test_auto_alone_engages_both_and_manual_disengages_both():
    m = machine()
    assert m.put(active=Active.auto) == Mode(Active.auto, True, True)
    assert m.put(active=Active.manual) == Mode()


def test_setpoint_engages_only_the_named_axis_and_keeps_the_other():
    m = machine()
    assert m.setpoint(depth=True, pitch=False) == Mode(Active.auto, True, False)
    assert m.setpoint(depth=False, pitch=True) == Mode(Active.auto, True, True)


def test_estop_from_any_state_is_latched_until_manual():
    for start in (Mode(), Mode(Active.auto, True, False), Mode(Active.trajectory, True, True),
                  Mode(Active.surface, True, True)):
        m = machine(start)
        assert m.estop().active is Active.estop
        with pytest.raises(ModeConflict, match="re-arm"):
            m.put(auto_depth=True)
        with pytest.raises(ModeConflict):
            m.setpoint(depth=True, pitch=False)
        with pytest.raises(ModeConflict):
            m.start_trajectory()
        with pytest.raises(ModeConflict):
            m.surface()
        assert m.mode.active is Active.estop
        assert m.put(active=Active.manual) == Mode()


def test_trajectory_is_left_by_stop_surface_or_estop_only():
    m = machine()
    m.start_trajectory()
    assert axes_driven(m.mode) == (True, True)
    with pytest.raises(ModeConflict, match="stop"):
        m.put(active=Active.manual)
    with pytest.raises(ModeConflict):
        m.setpoint(depth=True, pitch=False)
    assert m.stop_trajectory() == Mode(Active.auto, True, True)
    m.start_trajectory()
    assert m.surface().active is Active.surface


def test_stop_without_a_trajectory_conflicts():
    with pytest.raises(ModeConflict, match="no trajectory"):
        machine().stop_trajectory()


def test_surface_is_left_by_put_mode_only():
    m = machine()
    m.surface()
    with pytest.raises(ModeConflict, match="surfacing"):
        m.setpoint(depth=True, pitch=False)
    assert m.put(auto_depth=True) == Mode(Active.auto, True, False)


@pytest.mark.parametrize("active", [Active.trajectory, Active.surface, Active.estop])
def test_states_with_their_own_endpoint_are_refused_by_put(active):
    with pytest.raises(ModeRequestError, match="entered by"):
        machine().put(active=active)


def test_contradictory_requests_are_refused_and_change_nothing():
    m = machine(Mode(Active.auto, True, False))
    with pytest.raises(ModeRequestError):
        m.put(active=Active.manual, auto_depth=True)
    with pytest.raises(ModeRequestError):
        m.put(active=Active.auto, auto_depth=False, auto_pitch=False)
    assert m.mode == Mode(Active.auto, True, False)


def test_empty_put_changes_nothing():
    m = machine(Mode(Active.surface, True, True))
    assert m.put() == Mode(Active.surface, True, True)


# --- the published schema of PUT /api/mode is the set of combinations that exist ---------------
_ABSENT = object()
_STATES = [Mode(), Mode(Active.auto, True, False), Mode(Active.auto, False, True), Mode(Active.auto, True, True),
           Mode(Active.vehicle, vehicle_mode="alt_hold")]


def _bodies() -> list[dict[str, object]]:
    out = []
    for active in (_ABSENT, None, "manual", "auto", "vehicle", "trajectory", "flying"):
        for depth in (_ABSENT, None, True, False):
            for pitch in (_ABSENT, None, True, False):
                for vehicle_mode in (_ABSENT, None, "alt_hold", "cruise"):
                    fields = {"active": active, "auto_depth": depth, "auto_pitch": pitch, "vehicle_mode": vehicle_mode}
                    out.append({k: v for k, v in fields.items() if v is not _ABSENT})
    return out


def _put(state: Mode, body: dict[str, object]) -> str:
    """'ok', or the refusal's kind: 'invalid' (422) or 'conflict' (409)."""
    import json

    from pydantic import ValidationError

    from acrov_server.web.schemas import ModeIn

    try:
        parsed = ModeIn.model_validate_json(json.dumps(body))
        m = machine(state)
        m.put(active=None if parsed.active is None else Active(parsed.active), auto_depth=parsed.auto_depth,
              auto_pitch=parsed.auto_pitch, vehicle_mode=parsed.vehicle_mode)
    except (ValidationError, ModeRequestError):
        return "invalid"
    except ModeConflict:
        return "conflict"
    return "ok"


def test_the_published_mode_schema_admits_exactly_the_bodies_the_server_accepts():
    jsonschema_rs = pytest.importorskip("jsonschema_rs")
    from acrov_server.web.schemas import ModeIn

    schema = ModeIn.model_json_schema()
    assert [v["title"] for v in schema["oneOf"]] == ["ModeAxesIn", "ModeManualIn", "ModeAutoIn", "ModeVehicleIn"]
    validator = jsonschema_rs.validator_for(schema)
    admitted = refused = 0
    for body in _bodies():
        verdicts = {_put(state, body) for state in _STATES}
        if validator.is_valid(body):
            assert verdicts == {"ok"}, (body, verdicts)  # accepted in every state a command can be taken in
            admitted += 1
        else:
            assert verdicts == {"invalid"}, (body, verdicts)  # refused (422) in every state, whatever it holds
            # ... before the state is looked at: latched or flying a plan, still 422, not 409
            assert _put(Mode(Active.estop, False, False), body) == "invalid", body
            assert _put(Mode(Active.trajectory, True, True), body) == "invalid", body
            refused += 1
    # vehicle_mode absent or null (x 2): absent/null active 16 bodies, manual absent/null/false each (9), auto
    # alone or an axis true (4 + 7); vehicle_mode alt_hold: with 'vehicle' only, its axes absent/null/false (9)
    assert (admitted, refused) == (2 * (16 + 16 + 9 + 11) + 9, 448 - 113)


def test_vehicle_takes_a_vehicle_mode_and_both_axes_go_to_it():
    m = machine(Mode(Active.auto, True, True))
    assert m.put(active=Active.vehicle, vehicle_mode="alt_hold") == Mode(Active.vehicle, vehicle_mode="alt_hold")
    assert axes_driven(m.mode) == (False, False)
    with pytest.raises(ModeRequestError, match="needs vehicle_mode"):
        m.put(active=Active.vehicle)
    with pytest.raises(ModeRequestError, match="goes with"):
        m.put(active=Active.manual, vehicle_mode="stabilize")
    assert m.put(auto_depth=True) == Mode(Active.auto, True, False)  # ours takes depth back; pitch manual


def test_auto_with_one_axis_false_and_the_other_not_given_is_refused_in_every_state():
    """It would mean 'pitch only' while pitch is held and nothing at all otherwise: the axis alone says it."""
    for state in _STATES:
        m = machine(state)
        with pytest.raises(ModeRequestError, match=r'send it alone without .active., e.g. \{"auto_depth": false\}'):
            m.put(active=Active.auto, auto_depth=False)
        assert m.mode == state
    m = machine(Mode(Active.auto, True, True))
    assert m.put(auto_depth=False) == Mode(Active.auto, False, True)


def test_the_vehicle_s_own_mode_is_followed_from_any_state_but_estop() -> None:
    """follow_vehicle: the vehicle took a mode by itself (a pilot cannot ask for SURFACE as a vehicle mode)."""
    m = ModeMachine()
    m.start_trajectory()
    assert m.follow_vehicle("surface") == Mode(Active.vehicle, vehicle_mode="surface")
    assert axes_driven(m.mode) == (False, False)  # ours drives nothing
    m.put(active=Active.auto)
    assert m.mode == Mode(Active.auto, True, True)  # the pilot takes it back
    m.estop()
    assert m.follow_vehicle("alt_hold").active is Active.estop  # the e-stop stays
