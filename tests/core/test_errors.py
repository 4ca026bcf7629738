"""The one formatter of pydantic validation errors (acrov_core.errors)."""

from __future__ import annotations

from typing import Any

import pytest
from pydantic import BaseModel, Field, ValidationError, field_validator

from acrov_core.errors import describe_error, describe_errors, error_location, error_message, format_validation_error


class _Point(BaseModel):
    t_s: float = Field(ge=0)


class _Plan(BaseModel):
    name: str
    points: list[_Point]

    @field_validator("name")
    @classmethod
    def _named(cls, value: str) -> str:
        if not value:
            raise ValueError("Must not be empty")
        return value


def _errors(data: dict[str, Any]) -> ValidationError:
    with pytest.raises(ValidationError) as info:
        _Plan.model_validate(data)
    return info.value


BAD = {"name": "", "points": [{"t_s": 0}, {"t_s": -1}]}


def test_error_message_drops_pydantics_value_error_prefix():
    assert error_message({"msg": "Value error, Must not be empty"}) == "Must not be empty"
    assert error_message({"msg": "Input should be greater than 0"}) == "Input should be greater than 0"


def test_error_message_lowercase_and_missing_message():
    assert error_message({"msg": "Value error, Must not be empty"}, lowercase=True) == "must not be empty"
    assert error_message({}) == "invalid"
    assert error_message({"msg": ""}, lowercase=True) == "invalid"


@pytest.mark.parametrize(
    ("loc", "indexed", "default", "expected"),
    [
        (("points", 3, "t_s"), False, "(root)", "points.3.t_s"),
        (("points", 3, "t_s"), True, "(root)", "points[3].t_s"),
        ((3, "t_s"), True, "(root)", "[3].t_s"),
        ((), False, "(root)", "(root)"),
        ((), False, "settings", "settings"),
        (["body", "gains"], False, "(root)", "body.gains"),
    ],
)
def test_error_location(loc, indexed, default, expected):
    assert error_location(loc, indexed=indexed, default=default) == expected


def test_describe_errors_names_field_and_rule_in_pydantics_order():
    exc = _errors(BAD)
    assert describe_errors(exc) == ["name: Must not be empty",
                                    "points.1.t_s: Input should be greater than or equal to 0"]
    assert describe_errors(exc, prefix="plan.", indexed=True)[1] == \
        "plan.points[1].t_s: Input should be greater than or equal to 0"


def test_describe_error_never_echoes_the_input():
    err = {"loc": ("x",), "msg": "Input should be a finite number", "input": float("nan")}
    assert describe_error(err) == "x: Input should be a finite number"
    assert describe_error({"msg": "Value error, whole object"}, default="(gains)") == "(gains): whole object"


def test_format_validation_error_one_line_after_the_source():
    exc = _errors(BAD)
    assert format_validation_error(exc, source="plan.toml") == (
        "plan.toml: name: Must not be empty; points.1.t_s: Input should be greater than or equal to 0")
    assert format_validation_error(exc).startswith("name: Must not be empty; ")


def test_format_validation_error_of_another_exception_is_its_text():
    assert format_validation_error(ValueError("bad"), source="f.toml") == "f.toml: bad"
    assert format_validation_error(ValueError("bad")) == "bad"


def test_anything_with_errors_is_described():
    class RequestErrors:  # as FastAPI's RequestValidationError
        def errors(self) -> list[dict[str, Any]]:
            return [{"loc": ("query", "limit"), "msg": "Input should be a valid integer"}]

    assert describe_errors(RequestErrors()) == ["query.limit: Input should be a valid integer"]
