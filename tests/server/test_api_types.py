"""The wire contract: the error codes are one typed set, and the console's declarations are the schema's.

``acrov_server/frontend/types/api.d.ts`` is generated from the app's /openapi.json by the pinned openapi-typescript
(``make api-types``); the console's modules type what they read against it (``tsc`` in ``make typecheck``).
"""

from __future__ import annotations

import difflib
import importlib.util
from pathlib import Path
from types import ModuleType
from typing import get_args

from fastapi.openapi.utils import get_openapi

from acrov_server.web.app import add_wire_models
from acrov_server.control.refusals import ErrorCode
from acrov_server.web.errors import CODES
from acrov_server.web.schemas import ErrorOut

ROOT = Path(__file__).resolve().parents[2]


def _api_types() -> ModuleType:
    spec = importlib.util.spec_from_file_location("api_types", ROOT / "scripts" / "api_types.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_error_codes_are_one_literal_with_a_status_each() -> None:
    codes = get_args(ErrorCode)
    assert len(codes) == len(set(codes))
    assert set(codes) == set(CODES)
    assert ErrorOut.model_json_schema()["properties"]["code"]["enum"] == list(codes)


def test_the_websocket_frame_is_in_the_components_without_a_route() -> None:
    schema = get_openapi(title="t", version="0", routes=[])
    add_wire_models(schema)
    components = schema["components"]["schemas"]
    link = components["TelemetryFrame"]["properties"]["link"]
    assert {"$ref": "#/components/schemas/LinkStats"} in link["anyOf"]
    assert "received" in components["LinkStats"]["properties"]
    assert "dropped" in components["TelemetryFrame"]["properties"]


def test_the_committed_declarations_are_what_the_schema_generates() -> None:
    api_types = _api_types()
    document = api_types.openapi_document()
    assert document["components"]["schemas"]["ErrorOut"]["properties"]["code"]["enum"] == list(get_args(ErrorCode))
    committed = api_types.DECLARATIONS.read_text()
    generated = api_types.generate()
    if committed != generated:
        diff = "".join(list(difflib.unified_diff(committed.splitlines(True), generated.splitlines(True),
                                                 "committed", "generated"))[:60])
        raise AssertionError(f"acrov_server/frontend/types/api.d.ts is not what the current /openapi.json generates: run "
                             f"`{api_types.REGENERATE}` and commit it.\n{diff}")
    assert 'code: "invalid_input" |' in committed
    assert 'link?: components["schemas"]["LinkStats"] | null;' in committed
