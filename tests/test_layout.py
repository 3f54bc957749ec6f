"""The library's layering, read from the source with ``ast``: no import loops, imports only from a higher layer to a
lower one, the synthetic data generator used by one workflow module only, and no production code on examples."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = ROOT / "stgmm_lib"

# rank of each part of the library: a module may import only from parts of the same or a lower rank
LAYERS = {
    "core": 0,      # mixture, gmr, divergence, plotting, cache, notebook
    "stats": 1,
    "robot": 1,
    "stroke": 2,
    "skill": 2,
    "rl": 3,
    "thesis": 4,
    "workflow": 5,
    "cli": 6,
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def part_of(module: str) -> str:
    """The layer a library module belongs to."""
    parts = module.split(".")
    if len(parts) >= 2 and parts[1] in LAYERS:
        return parts[1]
    return "core" if len(parts) >= 1 else module


def imports_of(path: Path) -> set[str]:
    """Every module imported anywhere in the file (top level or inside functions), relative imports resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            found.add(module)
            # "from pkg import submodule" imports the submodule too
            found.update(f"{module}.{alias.name}" for alias in node.names)
    return found


def library_graph() -> dict[str, set[str]]:
    modules = {module_name(p): p for p in LIBRARY.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        graph[name] = {m for m in imports_of(path) if m in modules and m != name}
    return graph


def test_no_import_loops_between_modules():
    graph = library_graph()
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in graph[node]:
            if nxt.startswith(node + ".") or node.startswith(nxt + "."):
                continue  # a package and its own modules
            if state.get(nxt) == 1:
                loop = stack[stack.index(nxt):] + [nxt] if nxt in stack else [node, nxt]
                pytest.fail("import loop: " + " -> ".join(loop))
            if nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for start in sorted(graph):
        if start not in state:
            visit(start, [start])


def test_imports_run_from_higher_layers_to_lower():
    wrong = []
    for module, targets in library_graph().items():
        for target in targets:
            if LAYERS[part_of(target)] > LAYERS[part_of(module)]:
                wrong.append(f"{module} ({part_of(module)}) imports {target} ({part_of(target)})")
    assert not wrong, "imports against the layering:\n" + "\n".join(sorted(wrong))


def test_only_the_workflow_module_imports_the_data_generator():
    users = sorted(
        module_name(p) for p in LIBRARY.rglob("*.py") if any(m.split(".")[0] == "data_synth" for m in imports_of(p))
    )
    assert users == ["stgmm_lib.workflow"]


def test_no_production_code_imports_an_examples_module():
    production = list(LIBRARY.rglob("*.py")) + list((ROOT / "data_synth").rglob("*.py"))
    examples = {"data_synth.toy_trials"}
    assert not any(p.stem in ("examples", "toy_trials") for p in LIBRARY.rglob("*.py"))
    offenders = [module_name(p) for p in production
                 if module_name(p) not in examples and imports_of(p) & examples]
    assert not offenders, f"production modules importing examples: {offenders}"


TOP_LEVEL = {
    "core of chapter 2": {"mixture.py", "divergence.py", "gmr.py", "plotting.py"},
    "runs": {"cache.py", "workflow.py", "notebook.py", "cli.py", "parameters.py"},
    "the course": {"book.py", "exercises.py", "grading.py", "interactive.py"},
}
"""The only modules at the top of the library; everything else lives in a subpackage."""


def test_the_top_level_holds_only_the_core_the_runs_and_the_course():
    top = {p.name for p in LIBRARY.glob("*.py") if p.name != "__init__.py"}
    allowed = set().union(*TOP_LEVEL.values())
    assert top <= allowed, f"modules at the top level that belong in a subpackage: {sorted(top - allowed)}"


def test_every_subpackage_lists_its_public_names():
    for init in LIBRARY.glob("*/__init__.py"):
        tree = ast.parse(init.read_text(encoding="utf-8"))
        names = [n for n in tree.body if isinstance(n, ast.Assign) and any(
            getattr(t, "id", None) == "__all__" for t in n.targets)]
        assert names, f"{init.relative_to(ROOT)} has no __all__"


@pytest.mark.parametrize("folder", ["notebooks", "benchmarks"])
def test_notebooks_and_benchmarks_import_only_public_faces(folder):
    """Notebooks import from the faces only; benchmarks, which time the machinery beside a plain loop, may import its
    modules, but neither imports a private name."""
    import importlib

    wrong = []
    for path in sorted((ROOT / folder).glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not (isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("stgmm_lib")):
                continue
            parts = node.module.split(".")
            face = len(parts) == 1 or (len(parts) == 2 and (LIBRARY / parts[1] / "__init__.py").exists()) or (
                len(parts) == 2 and parts[1] in ("workflow", "notebook", "cache", "grading", "interactive"))
            if not face and folder == "notebooks":
                wrong.append(f"{path.name}: from {node.module} import ...")
                continue
            public = getattr(importlib.import_module(node.module), "__all__", None)
            for alias in node.names:
                if alias.name.startswith("_") or (public is not None and alias.name not in public):
                    wrong.append(f"{path.name}: {alias.name} is not public in {node.module}")
    assert not wrong, "\n".join(wrong)
