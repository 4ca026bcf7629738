"""The console's TypeScript declarations, generated from the server's OpenAPI document.

``make api-types`` (this script) builds the app's schema in-process (the default settings: the
document does not depend on a running vehicle), writes it to a temporary file and runs the pinned
``openapi-typescript`` (package.json, installed into ./node_modules by ``make node_modules``) on
it, writing ``acrov_server/frontend/types/api.d.ts``. ``tests/server/test_api_types.py`` runs the same steps
and fails when the committed file differs. The console's JSDoc types (``// @ts-check``,
``acrov_server/frontend/jsconfig.json``) import their shapes from it.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["ROOT", "DECLARATIONS", "GENERATOR", "REGENERATE", "openapi_document", "generate"]

ROOT = Path(__file__).resolve().parents[1]
DECLARATIONS = ROOT / "acrov_server" / "frontend" / "types" / "api.d.ts"
GENERATOR = ROOT / "node_modules" / ".bin" / "openapi-typescript"
#: What to run when the committed declarations are out of date.
REGENERATE = "make api-types"


def openapi_document() -> dict[str, Any]:
    """The app's /openapi.json, built in-process with the default settings (no socket, no loop)."""
    from acrov_server.web.app import create_app
    from acrov_server.settings import Settings

    return create_app(Settings()).openapi()


def generate() -> str:
    """The declarations the current schema gives (the text of ``acrov_server/frontend/types/api.d.ts``)."""
    if not GENERATOR.exists():
        raise FileNotFoundError(f"{GENERATOR} is missing: run `make node_modules` (npm ci from package-lock.json)")
    with tempfile.TemporaryDirectory(prefix="acrov-api-types-") as tmp:
        schema, out = Path(tmp) / "openapi.json", Path(tmp) / "api.d.ts"
        schema.write_text(json.dumps(openapi_document(), indent=1, sort_keys=False))
        # cwd=tmp: no redocly.yaml of the caller's folder changes the output.
        subprocess.run([str(GENERATOR), str(schema), "--output", str(out)], cwd=tmp, check=True,
                       capture_output=True, text=True, timeout=120)
        return out.read_text()


def main() -> int:
    text = generate()
    DECLARATIONS.parent.mkdir(parents=True, exist_ok=True)
    DECLARATIONS.write_text(text)
    print(f"wrote {DECLARATIONS.relative_to(ROOT)} ({len(text.splitlines())} lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
