"""The layers of docs/architecture.md, read from the imports (import-linter's contracts in pyproject.toml).

Every import counts: at the top, inside a function, or for types only. A test of each contract on
the real graph, and of the same contract on the graph with one import added, so that the check is
known to fail on an upward or circular import.
"""

from __future__ import annotations

from copy import deepcopy
from pathlib import Path
from typing import Any

import grimp
import pytest
from importlinter.api import read_configuration
from importlinter.contracts.acyclic_siblings import AcyclicSiblingsContract
from importlinter.contracts.layers import LayersContract
from importlinter.domain.contract import Contract

ROOT = Path(__file__).resolve().parents[2]
CONFIG = read_configuration(str(ROOT / "pyproject.toml"))
CONTRACT_TYPES: dict[str, type[Contract]] = {"layers": LayersContract, "acyclic_siblings": AcyclicSiblingsContract}


@pytest.fixture(scope="module")
def graph() -> grimp.ImportGraph:
    return grimp.build_graph(*CONFIG["session_options"]["root_packages"], cache_dir=None)


def _contract(contract_id: str) -> Contract:
    options = next(c for c in CONFIG["contracts_options"] if c.get("id") == contract_id)
    return CONTRACT_TYPES[options["type"]](name=options["name"], session_options=CONFIG["session_options"],
                                           contract_options=options)


def _kept(contract_id: str, graph: grimp.ImportGraph, *added: tuple[str, str]) -> bool:
    copy = deepcopy(graph)  # a contract check removes the imports it ignores from the graph it is given
    for importer, imported in added:
        copy.add_import(importer=importer, imported=imported, line_number=1, line_contents=f"import {imported}")
    return bool(_contract(contract_id).check(copy, verbose=False).kept)


def _ids() -> list[str]:
    return [c["id"] for c in CONFIG["contracts_options"]]


@pytest.mark.parametrize("contract_id", _ids())
def test_every_contract_is_kept(graph: grimp.ImportGraph, contract_id: str) -> None:
    check = _contract(contract_id).check(deepcopy(graph), verbose=False)
    assert check.kept, f"contract {contract_id!r} broken (run .venv/bin/lint-imports for the imports): {check.metadata}"


@pytest.mark.parametrize(("contract_id", "importer", "imported"), [
    ("core-layers", "acrov_core.plant.vehicle", "acrov_core.cli.run"),
    ("core-layers", "acrov_core.controllers.pid", "acrov_core.closed_loop.simulation"),
    ("core-layers", "acrov_core.sensing.sensors", "acrov_core.plant.thrusters"),  # siblings are independent
    ("server-layers", "acrov_server.control.modes", "acrov_server.web.app"),
    ("server-layers", "acrov_server.backends.sim", "acrov_server.control.supervisor"),
    ("packages", "acrov_core.plant.vehicle", "acrov_server.settings"),
    ("no-cycles", "acrov_core.plant.propellers", "acrov_core.plant.thrusters"),
    ("no-cycles", "acrov_server.web.access", "acrov_server.web.app"),
])
def test_one_added_import_breaks_the_contract(graph: grimp.ImportGraph, contract_id: str, importer: str,
                                              imported: str) -> None:
    assert _kept(contract_id, graph)
    assert not _kept(contract_id, graph, (importer, imported))


def _layer_names(contract_id: str) -> set[str]:
    options: dict[str, Any] = next(c for c in CONFIG["contracts_options"] if c["id"] == contract_id)
    return {name.strip() for layer in options["layers"] for name in layer.split("|")}


@pytest.mark.parametrize(("contract_id", "package"), [("core-layers", "acrov_core"), ("server-layers", "acrov_server")])
def test_every_package_is_in_a_layer(contract_id: str, package: str) -> None:
    """A new package or top-level module must be given its place: it cannot escape the layering."""
    folder = ROOT / package
    children = {f"{package}.{p.stem if p.is_file() else p.name}" for p in folder.iterdir()
                if (p.is_dir() and (p / "__init__.py").exists()) or (p.suffix == ".py" and p.stem != "__init__")}
    assert children == _layer_names(contract_id)
