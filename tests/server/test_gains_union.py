"""Gains per controller in /openapi.json: what the schema admits is what the server accepts (issue 27, item 4).

``PUT /api/controller`` names the controller: its body is a union tagged by ``name``, each variant
with that controller's gains only. The gain edits change the active controller's gains: their body
is one of the controllers' gain changes, and another controller's are refused with 409
``other_controller`` (``ok: false`` in the dry run), naming the field, with nothing changed.
"""

from __future__ import annotations

from typing import Any, Iterator

import pytest

from acrov_client import AcrovClient
from acrov_core.controllers.registry import CONTROLLERS
from acrov_server.settings import Settings
from acrov_server.web.app import create_app
from acrov_server.web.schemas import gains_component

jsonschema_rs = pytest.importorskip("jsonschema_rs")


@pytest.fixture(scope="module")
def document() -> dict[str, Any]:
    result: dict[str, Any] = create_app(Settings()).openapi()
    return result


def _validator(document: dict[str, Any], schema: dict[str, Any]) -> Any:
    """A validator of ``schema`` whose references resolve in ``document``."""
    return jsonschema_rs.validator_for({**schema, "components": document["components"]})


def _field_of(owner: str, *, not_of: str) -> str | None:
    """A gain field of controller ``owner`` that controller ``not_of`` lacks (None: it has them all)."""
    theirs = CONTROLLERS[not_of].Gains.model_fields
    return next((f for f in CONTROLLERS[owner].Gains.model_fields if f not in theirs), None)


def _default(name: str, field: str) -> Any:
    return CONTROLLERS[name].Gains().model_dump()[field]


PID_ONLY = "derivative_filter_s"  # pid's, no other controller's
L1 = "omega"  # the L1 family's, not pid's nor nasf's


def test_the_switch_body_is_a_union_tagged_by_the_controllers_name(document: dict[str, Any]) -> None:
    switch = document["components"]["schemas"]["ControllerSwitchIn"]
    mapping = switch["discriminator"]["mapping"]
    assert switch["discriminator"]["propertyName"] == "name"
    assert list(mapping) == list(CONTROLLERS)  # every controller, in the registry's order
    assert [v["$ref"] for v in switch["oneOf"]] == list(mapping.values())
    validator = _validator(document, switch)
    for name, cls in CONTROLLERS.items():
        defaults = cls.Gains().model_dump(mode="json")
        assert validator.is_valid({"name": name})
        assert validator.is_valid({"name": name, "gains": None})
        assert validator.is_valid({"name": name, "gains": defaults})  # every field of its own
        for other in CONTROLLERS:
            field = _field_of(other, not_of=name)
            if field is not None:  # another controller's field, under this name: refused
                assert not validator.is_valid({"name": name, "gains": {field: _default(other, field)}}), (name, other)
    assert not validator.is_valid({"name": "nope"})
    assert not validator.is_valid({"gains": {}})


def test_the_gain_edits_body_is_one_of_the_controllers_gain_changes(document: dict[str, Any]) -> None:
    for path, method in (("/api/controller/gains", "patch"), ("/api/controller/gains/validate", "post")):
        schema = document["paths"][path][method]["requestBody"]["content"]["application/json"]["schema"]
        assert schema["anyOf"] == [{"$ref": f"#/components/schemas/{gains_component(n)}"} for n in CONTROLLERS]
        validator = _validator(document, schema)
        for name in CONTROLLERS:
            component = document["components"]["schemas"][gains_component(name)]
            assert component["additionalProperties"] is False and "required" not in component
            assert validator.is_valid(CONTROLLERS[name].Gains().model_dump(mode="json"))
        assert not validator.is_valid({"no_such_gain": 1.0})
        assert not validator.is_valid({PID_ONLY: 0.1, L1: 10.0})  # no controller has both
        assert not validator.is_valid({"depth_kp": True})  # strict: a bool is no number


@pytest.fixture
def pid(shared: Any) -> Iterator[AcrovClient]:
    from .conftest import TOKEN

    with AcrovClient(shared.url, token=TOKEN, timeout_s=60.0) as c:  # a gain check on a loaded machine
        c.reset_sim(seed=1, controller="pid", default_gains=True)
        yield c


def _all_gains(c: AcrovClient) -> dict[str, dict[str, Any]]:
    return {info.name: info.current for info in c.controllers().controllers}


def test_another_controllers_gain_edit_is_409_naming_the_field_and_changes_nothing(pid: AcrovClient) -> None:
    field = L1
    before = (_all_gains(pid), pid.controllers().active)
    answer = pid.http.patch("/api/controller/gains", json={field: 1.0})
    assert answer.status_code == 409, answer.text
    body = answer.json()
    assert body["code"] == "other_controller"
    assert body["detail"].startswith(f"gains.{field}: a gain of l1")
    assert "not of the active controller pid" in body["detail"] and "PUT /api/controller" in body["detail"]
    assert (_all_gains(pid), pid.controllers().active) == before

    dry = pid.http.post("/api/controller/gains/validate", json={field: 1.0})
    assert dry.status_code == 200, dry.text
    assert dry.json()["ok"] is False and dry.json()["errors"] == [body["detail"]]
    assert (_all_gains(pid), pid.controllers().active) == before


def test_fields_of_no_single_controller_stay_422_and_change_nothing(pid: AcrovClient) -> None:
    before = _all_gains(pid)
    for change in ({PID_ONLY: 0.1, L1: 10.0}, {"no_such_gain": 1.0}):
        answer = pid.http.patch("/api/controller/gains", json=change)
        assert answer.status_code == 422, answer.text
        assert answer.json()["code"] == "gains_refused"
        assert [p["loc"] for p in answer.json()["detail"]] == [["body", "gains"]]
    switch = pid.http.put("/api/controller", json={"name": "nasf", "gains": {L1: 10.0}})
    assert switch.status_code == 422 and L1 in switch.text, switch.text
    assert _all_gains(pid) == before and pid.controllers().active == "pid"


def test_the_active_controllers_own_edit_still_applies(pid: AcrovClient) -> None:
    applied = pid.http.patch("/api/controller/gains", json={PID_ONLY: _default("pid", PID_ONLY)})
    assert applied.status_code == 200 and applied.json()["ok"], applied.text
    switched = pid.http.put("/api/controller", json={"name": "l1", "gains": {L1: _default("l1", L1)}})
    assert switched.status_code == 200 and switched.json()["controller"] == "l1", switched.text
    answer = pid.http.patch("/api/controller/gains", json={PID_ONLY: 0.1})  # pid's is now another's
    assert answer.status_code == 409 and answer.json()["code"] == "other_controller"
    assert answer.json()["detail"].startswith(f"gains.{PID_ONLY}: a gain of pid, not of the active controller l1")


def test_an_integer_gain_given_as_a_whole_float_is_taken_as_the_document_says(pid: AcrovClient) -> None:
    """JSON Schema's ``integer`` admits 20.0: the published ``substeps`` is one, so the server takes it."""
    assert pid.http.put("/api/controller", json={"name": "l1", "gains": {"substeps": 20.0}}).status_code == 200
    dry = pid.http.post("/api/controller/gains/validate", json={"substeps": 20.0})
    assert dry.status_code == 200 and dry.json()["ok"] and dry.json()["gains"]["substeps"] == 20, dry.text
    applied = pid.http.patch("/api/controller/gains", json={"substeps": 20.0})
    assert applied.status_code == 200 and applied.json()["gains"]["substeps"] == 20, applied.text
    before = _all_gains(pid)
    for refused in (20.5, "20", True):
        answer = pid.http.patch("/api/controller/gains", json={"substeps": refused})
        assert answer.status_code == 422 and answer.json()["code"] == "gains_refused", (refused, answer.text)
        assert "gains.substeps" in answer.json()["detail"][0]["msg"]
    assert _all_gains(pid) == before


def test_gains_whose_stability_cannot_be_computed_are_refused_not_a_server_error(monkeypatch: Any) -> None:
    """A loop that is not finite (gains in range, e.g. an L1 mass of 1e-300 kg) makes numpy raise: refused."""
    import numpy as np

    import acrov_core.analysis.validation as validation
    from acrov_server.jobs.work import check_gains

    def not_finite(*_args: Any, **_kwargs: Any) -> Any:
        raise np.linalg.LinAlgError("Array must not contain infs or NaNs")

    monkeypatch.setattr(validation, "validate_gain_change", not_finite)
    cls = CONTROLLERS["l1"]
    from acrov_core.controllers.base import ControllerContext

    verdict = check_gains(cls, cls.Gains().model_dump(mode="json"), {"mz_kg": 1e-300}, ControllerContext())
    assert not verdict.ok
    assert verdict.errors == ["gains: the stability analysis cannot be computed for these gains (Array must not "
                              "contain infs or NaNs): refused, nothing is proven"]


def test_an_overflow_in_the_stability_analysis_is_a_refusal_not_a_warning(monkeypatch: Any) -> None:
    """Gains at the ends of their ranges may overflow the analysis: no margin is proven, so refused (no infs)."""
    import warnings

    import numpy as np

    import acrov_core.analysis.validation as validation
    from acrov_core.controllers.base import ControllerContext
    from acrov_server.jobs.work import check_gains

    def overflowing(*_args: Any, **_kwargs: Any) -> Any:
        return np.float64(1e300) * np.float64(1e300)

    monkeypatch.setattr(validation, "validate_gain_change", overflowing)
    cls = CONTROLLERS["l1"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning would fail here
        verdict = check_gains(cls, cls.Gains().model_dump(mode="json"), {"depth_k": 1e9}, ControllerContext())
    assert not verdict.ok and "overflow" in verdict.errors[0] and "nothing is proven" in verdict.errors[0]
