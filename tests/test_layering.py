"""The layering the layout promises (ARCHITECTURE.md): ``paper_env`` and ``agents`` never
import each other (nor ``reproduce``); inside ``reproduce`` the run store (``store/``)
imports nothing above it, ``run/`` (which writes run data) never imports ``analysis/``
(which reads it), neither imports a study (``studies/``), and no module of the three
packages imports, even inside a function, a module that imports it back (issue 31)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


PACKAGES = ("agents", "paper_env", "reproduce")


def _imports(path: Path, root: Path = ROOT) -> set[str]:
    """Absolute names of every module ``path`` imports (relative imports resolved)."""
    package = ".".join(path.relative_to(root).with_suffix("").parts[:-1])
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parts, base]) if base else ".".join(parts)
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names}
    return out


FLOORS = ("reproduce.store", "reproduce.run", "reproduce.analysis", "reproduce.studies",
          "reproduce.cli")  # fmt: skip
"""``reproduce/``'s floors, lowest first (ARCHITECTURE.md): each imports only those below."""
STORE_ALSO = ("agents", "torch", "reproduce.cli_args", "reproduce.parl_crosscheck")
"""What the run store, torch-free and below everything, may not import besides the floors."""
RULES = [("paper_env", ("agents", "reproduce")), ("agents", ("paper_env", "reproduce"))] + [
    (floor.replace(".", "/"), (*(STORE_ALSO if not i else ()), *FLOORS[i + 1 :]))
    for i, floor in enumerate(FLOORS[:-1])
]


@pytest.mark.parametrize(("folder", "forbidden"), RULES)
def test_no_forbidden_imports(folder, forbidden):
    bad = []
    for path in sorted((ROOT / folder).rglob("*.py")):
        for name in _imports(path):
            if any(name == f or name.startswith(f + ".") for f in forbidden):
                bad.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not bad, "\n".join(bad)


def test_the_check_sees_relative_imports():
    names = _imports(ROOT / "reproduce" / "studies" / "calibration" / "table.py")
    assert "reproduce.studies.calibration.plan" in names and "reproduce.analysis.metrics" in names


def test_provenance_reads_the_whole_checkout():
    """The manifests' commit and dirty flag come from the folder that holds all three
    packages, not from ``reproduce/`` alone (where ``git status -- .`` would miss edits to
    ``agents/`` and ``paper_env/``)."""
    from reproduce.run import train

    assert train.CHECKOUT == ROOT
    assert {"agents", "paper_env", "reproduce"} <= {p.name for p in train.CHECKOUT.iterdir()}


def _modules(root: Path) -> dict[str, Path]:
    """Every module of ``PACKAGES`` under ``root`` by its dotted name (a package's
    ``__init__.py`` by the package's)."""
    out = {}
    for top in PACKAGES:
        for path in sorted((root / top).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """Module -> the project's modules it imports anywhere in its text, inside functions
    included; a name is the longest module that holds it (``from agents.batch import Noise``
    is ``agents.batch``, ``from . import cost`` in ``reproduce/run`` is
    ``reproduce.run.cost``). A package's ``__init__`` importing its own submodules (to
    re-export them) is no edge: Python runs it before any of them anyway."""
    modules = _modules(root)

    def resolve(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph = {}
    for mod, path in modules.items():
        names = [n for n in _imports(path, root) if n.split(".")[0] in PACKAGES]
        own = mod + "." if path.name == "__init__.py" else None
        graph[mod] = {
            t for t in map(resolve, names) if t and t != mod and not (own and t.startswith(own))
        }
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles: strongly connected components of more than one module
    (Tarjan's algorithm), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def _describe(graph: dict[str, set[str]], found: list[list[str]]) -> str:
    lines = ["import circles (imports inside functions count):"]
    for component in found:
        lines.append("  " + " <-> ".join(component))
        lines += [
            f"    {a} imports {b}" for a in component for b in sorted(graph[a]) if b in component
        ]
    return "\n".join(lines)


def test_no_import_circles():
    graph = import_graph()
    found = circles(graph)
    assert not found, _describe(graph, found)


def test_the_circle_check_sees_imports_inside_functions():
    graph = import_graph()
    assert "reproduce.run.launch_ray" in graph["reproduce.run.launch"]  # inside run_all
    assert "reproduce.run.env_run" in graph["reproduce.run.worker"]  # inside train_one
    assert "agents.own_critic" in graph["agents.mptnce"]


def test_the_circle_check_finds_a_circle_through_a_function(tmp_path):
    files = {
        "agents/__init__.py": "from agents.a import x\nfrom .c import z\n",
        "agents/a.py": "x = 1\n\n\ndef f():\n    from .b import y\n\n    return y\n",
        "agents/b.py": "from agents.a import x\n\ny = x\n",
        "agents/c.py": "from agents import x\n\nz = x\n",  # re-exported: no circle
        "reproduce/__init__.py": "",
        "reproduce/run/__init__.py": "",
        "reproduce/run/d.py": "def g():\n    from ..e import w\n",
        "reproduce/e.py": "import reproduce.run.d\n\nw = 0\n",
    }
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    graph = import_graph(tmp_path)
    assert circles(graph) == [["agents.a", "agents.b"], ["reproduce.e", "reproduce.run.d"]]
    assert "agents.b imports agents.a" in _describe(graph, circles(graph))


def test_the_checkout_is_defined_once_and_every_user_takes_it_from_there():
    """``CHECKOUT`` is ``reproduce/store/identity.py``'s alone: files move to other depths,
    and a second ``parents[k]`` would go stale silently. Every module that names it gets
    the same folder."""
    import importlib

    from reproduce.store.identity import CHECKOUT

    assert CHECKOUT == ROOT
    users = []
    for name, path in _modules(ROOT).items():
        text = path.read_text()
        if name != "reproduce.store.identity":
            assert "parents[" not in text.replace("Path(__file__).resolve().parent ", ""), name
        if re.search(r"\bCHECKOUT\b", text) and name != "reproduce.store.identity":
            users.append(name)
    assert len(users) >= 4
    for name in users:
        assert importlib.import_module(name).CHECKOUT == ROOT, name


REPORTS = sorted(
    {".".join(p.relative_to(ROOT).with_suffix("").parts) for p in [
        *ROOT.glob("reproduce/studies/*/table.py"), *ROOT.glob("reproduce/studies/*/report.py"),
        *ROOT.glob("reproduce/store/[!_]*.py")]}
    | {"reproduce.analysis.report", "reproduce.studies.readme", "reproduce.studies.summary",
       "reproduce.studies.reruns.compare", "reproduce.studies.stability.fit",
       "reproduce.studies.env_runs.curves", "reproduce.run.check", "reproduce.run.cost"}
)  # fmt: skip
"""The report path and the results check: they read files, and need no torch to do it."""


def test_the_report_path_does_not_load_torch():
    import subprocess
    import sys

    code = "import sys; import " + ", ".join(REPORTS) + "; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True)  # fmt: skip
    assert out.stdout.strip() == "False", "importing the report modules loaded torch"


def test_the_agents_package_exports_every_public_name_lazily():
    import agents

    assert sorted(agents.__all__) == sorted(agents._WHERE)
    for name in agents.__all__:
        assert getattr(agents, name).__name__ == name or callable(getattr(agents, name))


def test_building_the_parser_loads_only_the_studies_commands():
    """``reproduce --help`` (every study's parser) imports each study's ``commands`` only:
    what a verb runs is imported by its handler, so the parser loads neither torch, scipy
    nor pandas, nor any module of ``run/``, ``analysis/`` or ``store/``."""
    import subprocess
    import sys

    code = ("import sys; from reproduce.cli import build_parser; build_parser(); "
            "print(sorted({m if m.startswith('reproduce') else m.split('.')[0] for m in "
            "sys.modules if m.split('.')[0] in ('torch', 'scipy', 'pandas') or m.startswith("
            "('reproduce.run', 'reproduce.analysis', 'reproduce.store'))}))")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True)  # fmt: skip
    assert out.stdout.strip() == "[]", out.stdout
