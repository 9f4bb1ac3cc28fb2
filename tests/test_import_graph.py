"""No import circles in any package: each package's modules import one another as a directed acyclic graph.

import-linter's contracts (pyproject.toml) check the layers between and inside the packages; this
checks what they leave open, a circle among modules of one layer. Imports made for type checkers
only are left out, as the contracts do.
"""

from __future__ import annotations

import grimp
import networkx as nx
import pytest

PACKAGES = ("planner", "missions", "gateway", "sitl_stubs", "zsp")


def import_graph(package: str) -> nx.DiGraph:
    """Module → modules it imports (at any depth of the package, function-level imports included)."""
    graph = grimp.build_graph(package, exclude_type_checking_imports=True)
    imports = nx.DiGraph()
    imports.add_nodes_from(graph.modules)
    for module in graph.modules:
        imports.add_edges_from((module, other) for other in graph.find_modules_directly_imported_by(module)
                               if other.split(".")[0] == package)
    return imports


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_circles(package):
    assert circles_of(package) == []


def circles_of(package: str) -> list[list[str]]:
    imports = import_graph(package)
    return [sorted(c) for c in nx.strongly_connected_components(imports) if len(c) > 1]


def test_a_circle_is_found(tmp_path, monkeypatch):
    """The check can fail: a package whose two modules import each other (one inside a function)."""
    package = tmp_path / "circled"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from circled import b\n")
    (package / "b.py").write_text("def late():\n    from circled import a\n    return a\n")
    (package / "c.py").write_text("import circled.a\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert circles_of("circled") == [["circled.a", "circled.b"]]
