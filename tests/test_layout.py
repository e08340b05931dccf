"""The house's layout, checked from the code's own imports (ast; nothing is imported or run).

- no import cycle among the project's modules (any import statement, anywhere in a file);
- the floors: ``uavtrack_env`` imports nothing from ``baselines`` or ``agents``; ``baselines`` nothing from
  ``agents``; none of them anything from ``experiments`` (the scripts above them; ``uavtrack-paper`` finds its
  script by name when run, :func:`agents.commands.paper_reproduction`);
- no private name (``_x``) imported from another module (a package may import its own private modules);
- no facade: a name is imported from the module that defines it, not from one that imports it from
  elsewhere (a package's ``__init__`` may hand names on: ``baselines.POLICIES``);
- no module over :data:`MAX_LINES` lines; no ``eval()`` call in the packages;
- the rooms of ``agents/`` (:data:`AGENT_ROOMS`, drawn in docs/developing.md): a room imports only rooms below it.

Each check runs on the repository and, to show it can fail, on a small tree written for the test.
"""

from __future__ import annotations

import ast
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PKGS = ("uavtrack_env", "baselines", "agents", "experiments")
FLOORS = {"uavtrack_env": 0, "baselines": 1, "agents": 2, "experiments": 3}
"""A package imports only packages on its floor or below."""
MAX_LINES = 600
AGENT_ROOMS = {
    "ground": 0,  # agents/cli.py, errors.py, rayutil.py, wrappers.py (AGENT_TOP)
    "interface": 1,  # what a learned agent puts between itself and the env
    "files": 2,  # agent folders, safe formats, loading, the loader registry
    "harness": 3,  # the episodes, metrics, statistics, reports, results, the benchmark
    "search": 4,  # policy search
    "training": 4,
    "scale": 5,  # Ray: sweeps, RLlib
    "programs": 6,  # agents/commands.py, bench.py, card.py and __init__.py (the front door: agents.load_agent)
}
"""The rooms of ``agents/`` (a subpackage, or a module at its top) by floor: a room imports only rooms on lower
floors (so neither search nor training imports the other, and nothing below training imports it)."""
AGENT_TOP = {"cli": "ground", "errors": "ground", "rayutil": "ground", "wrappers": "ground", "": "programs"}
AGENT_TOP |= {"commands": "programs", "bench": "programs", "card": "programs"}
"""The modules at the top of ``agents/`` and their rooms."""


def _modules(root: str) -> dict[str, str]:
    out = {}
    for pkg in PKGS:
        for folder, _, names in os.walk(os.path.join(root, pkg)):
            for n in names:
                if n.endswith(".py"):
                    path = os.path.join(folder, n)
                    mod = os.path.relpath(path, root)[:-3].replace(os.sep, ".")
                    out[mod.removesuffix(".__init__")] = path
    return out


def _imports(mod: str, path: str, mods: dict) -> list[tuple[str, str, int]]:
    """(imported module, imported name or '', line) of every import in ``path``, resolved to project modules."""
    pkg = mod if path.endswith("__init__.py") else mod.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(ast.parse(open(path).read(), path)):
        if isinstance(node, ast.Import):
            pairs = [(a.name, "") for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                root = ".".join(base + ([node.module] if node.module else []))
            else:
                root = node.module or ""
            pairs = [(f"{root}.{a.name}", "") if f"{root}.{a.name}" in mods else (root, a.name) for a in node.names]
        else:
            continue
        for target, name in pairs:
            while target and target not in mods:
                target = target.rsplit(".", 1)[0] if "." in target else ""
            if target and target != mod:
                out.append((target, name, node.lineno))
    return out


def _top_level(path: str) -> tuple[set, dict]:
    """(names a module defines at its top level, names it imports there -> the module they come from)."""
    defined, imported = set(), {}
    tree = ast.parse(open(path).read(), path)
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef) and node in tree.body:
            defined.add(node.name)
        elif isinstance(node, ast.Assign | ast.AnnAssign) and node in tree.body:
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            defined |= {n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)}
    for node in tree.body:
        if isinstance(node, ast.If | ast.Try):  # optional definitions (try: import ... except: def ...)
            defined |= {n.name for n in ast.walk(node) if isinstance(n, ast.FunctionDef | ast.ClassDef)}
        if isinstance(node, ast.ImportFrom):
            for a in node.names:
                imported[a.asname or a.name] = node
    return defined, imported


def problems(root: str = ROOT) -> list[str]:
    """Every breach of the module docstring's rules in the tree at ``root`` (empty: the house is in order)."""
    mods = _modules(root)
    graph = {m: set() for m in mods}
    tops = {m: _top_level(path) for m, path in mods.items()}
    found = []
    for m, path in mods.items():
        rel = os.path.relpath(path, root)
        lines = open(path).read().count("\n")
        if lines > MAX_LINES:
            found.append(f"{rel}: {lines} lines (at most {MAX_LINES})")
        for node in ast.walk(ast.parse(open(path).read(), path)):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "eval":
                found.append(f"{rel}:{node.lineno} calls eval()")
        for target, name, line in _imports(m, path, mods):
            graph[m].add(target)
            if FLOORS[target.split(".")[0]] > FLOORS[m.split(".")[0]]:
                found.append(f"{rel}:{line} imports {target} (a floor above {m.split('.')[0]})")
            if name.startswith("_") and not name.startswith("__"):
                found.append(f"{rel}:{line} imports the private name {name} of {target}")
            defined, imported = tops[target]
            facade = name and not mods[target].endswith("__init__.py") and name not in defined and name in imported
            if facade:
                found.append(f"{rel}:{line} imports {name} from {target}, which only hands it on (a facade)")
            private_module = target.rsplit(".", 1)[-1].startswith("_") and not target.endswith("__init__")
            if private_module and target.rsplit(".", 1)[0] != m.rsplit(".", 1)[0] and target.rsplit(".", 1)[0] != m:
                found.append(f"{rel}:{line} imports the private module {target} from outside its package")
    found += [f"import cycle: {' <-> '.join(c)}" for c in _cycles(graph)]
    rooms = {m: _room(m) for m in graph}
    found += [
        f"{m}: the room {r} has no floor in AGENT_ROOMS" for m, r in rooms.items() if r not in (None, *AGENT_ROOMS)
    ]
    for m, targets in graph.items():
        for t in targets:
            a, b = rooms[m], rooms[t]
            if a in AGENT_ROOMS and b in AGENT_ROOMS and a != b and AGENT_ROOMS[b] >= AGENT_ROOMS[a]:
                found.append(f"{m} imports {t}: the room {b} is not below {a}")
    return found


def _room(mod: str) -> str | None:
    """The room of ``agents/`` that ``mod`` belongs to: its subpackage, or itself at the top (None outside agents)."""
    parts = mod.split(".")
    if parts[0] != "agents":
        return None
    name = parts[1] if len(parts) > 1 else ""
    return AGENT_TOP.get(name, name) if len(parts) <= 2 else name


def _cycles(graph: dict[str, set]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]
    for start in graph:
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter[0]
        counter[0] += 1
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def test_the_repository_keeps_its_layout():
    assert problems() == []


def _tree(tmp_path, files: dict[str, str]) -> str:
    for pkg in PKGS:
        (tmp_path / pkg).mkdir(exist_ok=True)
        (tmp_path / pkg / "__init__.py").write_text("")
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    return str(tmp_path)


@pytest.mark.parametrize(
    "files, expected",
    [
        (
            {"agents/a.py": "from .b import x\n", "agents/b.py": "from . import a\n"},
            "import cycle: agents.a <-> agents.b",
        ),
        ({"uavtrack_env/core.py": "from agents import x\n"}, "imports agents (a floor above uavtrack_env)"),
        ({"baselines/law.py": "import agents.x\n"}, "imports agents (a floor above baselines)"),
        ({"agents/a.py": "from experiments import study\n"}, "imports experiments (a floor above agents)"),
        (
            {"agents/a.py": "from .b import _helper\n", "agents/b.py": ""},
            "imports the private name _helper of agents.b",
        ),
        (
            {"agents/a.py": "from uavtrack_env import _ops\n", "uavtrack_env/_ops.py": ""},
            "private module uavtrack_env._ops",
        ),
        ({"agents/big.py": "x = 1\n" * (MAX_LINES + 1)}, f"{MAX_LINES + 1} lines"),
        ({"baselines/bad.py": "y = eval('1')\n"}, "calls eval()"),
        (
            {
                "agents/home.py": "def f(): ...\n",
                "agents/face.py": "from .home import f\n",
                "agents/user.py": "from .face import f\n",
            },
            "imports f from agents.face, which only hands it on",
        ),
        (
            {
                "agents/files/__init__.py": "",
                "agents/training/__init__.py": "",
                "agents/training/run.py": "",
                "agents/files/io.py": "from ..training.run import x\n",
            },
            "the room training is not below files",
        ),
        (
            {
                "agents/search/__init__.py": "",
                "agents/training/__init__.py": "",
                "agents/training/run.py": "",
                "agents/search/ce.py": "from ..training.run import x\n",
            },
            "the room training is not below search",
        ),
    ],
)
def test_each_rule_catches_its_breach(tmp_path, files, expected):
    found = problems(_tree(tmp_path, files))
    assert any(expected in p for p in found), found


def test_a_package_may_use_its_own_private_modules(tmp_path):
    files = {"uavtrack_env/_ops.py": "", "uavtrack_env/core.py": "from . import _ops\nfrom ._ops import clip\n"}
    assert problems(_tree(tmp_path, files)) == []
