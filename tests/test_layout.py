"""The house rules, checked on the source: who may import whom, no cycles, small modules,
``__all__`` everywhere, a library that never prints."""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("sfs_base", "profiles", "sfs", "cam", "drivers", "sfs_cam")
MAX_LINES = 400


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def imports(name: str, path: Path, top_level_only: bool) -> set[str]:
    """Modules ``name`` imports (resolved relative imports; TYPE_CHECKING blocks skipped)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    def take(node: ast.stmt) -> None:
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")
                up = up[: len(up) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)

    def visit(nodes: list[ast.stmt]) -> None:  # what runs at import time
        for node in nodes:
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                continue
            take(node)
            if isinstance(node, (ast.If, ast.Try)):
                visit(node.body + getattr(node, "orelse", []) + [s for h in getattr(node, "handlers", []) for s in h.body])

    if top_level_only:
        visit(tree.body)
    else:
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                take(node)
    known = modules()
    return {m for m in found if m in known or m.split(".")[0] in PACKAGES}


def _ours(mods: set[str]) -> set[str]:
    known = modules()
    return {m for m in mods if m in known}


def test_layers():
    bad = []
    for name, path in modules().items():
        top = name.split(".")[0]
        for m in _ours(imports(name, path, top_level_only=False)):
            mt = m.split(".")[0]
            if top == "sfs" and mt in ("cam", "drivers", "sfs_cam"):
                bad.append(f"{name} imports {m}: the design core imports nothing downstream")
            if top == "sfs" and not name.startswith("sfs.unfold") and m.startswith("sfs.unfold"):
                bad.append(f"{name} imports {m}: the design core does not use unfolding")
            if top in ("cam", "drivers") and mt == "sfs":
                bad.append(f"{name} imports {m}: cam and drivers stand on sfs_base, not on the design core")
            if top == "sfs_base" and mt != "sfs_base":
                bad.append(f"{name} imports {m}: sfs_base is what every package stands on; it imports none")
            if top == "drivers" and mt in ("cam", "sfs_cam"):
                bad.append(f"{name} imports {m}: drivers sit below cam and the CLI")
            if top == "profiles" and mt not in ("profiles", "sfs_base"):
                bad.append(f"{name} imports {m}: profiles are read by every package and stand on sfs_base alone")
            if top == "cam" and mt == "sfs_cam":
                bad.append(f"{name} imports {m}: the library never imports the CLI")
            if name.startswith("sfs_cam.cmd_") and m.startswith("sfs_cam.cmd_") and m != name:
                bad.append(f"{name} imports {m}: commands share code through sfs_cam modules, not each other")
    assert not bad, "\n".join(bad)


def test_no_import_cycles():
    known = modules()
    graph = {n: _ours(imports(n, p, top_level_only=True)) - {n} for n, p in known.items()}
    # a package's __init__ importing its own submodules is not a cycle through them
    for n in graph:
        graph[n] = {m for m in graph[n] if not n.startswith(m + ".")}
    state: dict[str, int] = {}
    stack: list[str] = []

    def dfs(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state:
                found = dfs(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state:
            cycle = dfs(n)
            assert cycle is None, " -> ".join(cycle)


@pytest.mark.parametrize("name", sorted(modules()))
def test_module_rules(name):
    path = modules()[name]
    text = path.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= MAX_LINES, f"{name} has {len(text.splitlines())} lines (at most {MAX_LINES})"
    tree = ast.parse(text)
    leaf = name.rsplit(".", 1)[-1]
    if path.name != "__init__.py" and not leaf.startswith(("_", "cmd_")) and name not in ("sfs_cam.cli",):
        assert any(isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "__all__" for t in n.targets)
                   for n in tree.body), f"{name} has no __all__"
    if not name.startswith("sfs_cam"):
        prints = [n.lineno for n in ast.walk(tree)
                  if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "print"]
        assert not prints, f"{name} prints (lines {prints}): the library reports through return values"


def _clashes(owners: dict[str, list[str]]) -> dict[str, list[str]]:
    """Our top-level names that a distribution other than sfs-cam also claims."""
    ours = ("sfs_base", "sfs", "cam", "drivers", "profiles", "sfs_cam")
    return {n: sorted(set(owners.get(n, [])) - {"sfs-cam"}) for n in ours if set(owners.get(n, [])) - {"sfs-cam"}}


def test_no_installed_distribution_claims_our_top_level_names():
    """The wheel installs the top-level packages the project card asks for (sfs, cam,
    drivers, profiles) and sfs_cam. Next to every distribution installed with it (its
    dependencies and the test tools), none of those names is claimed by another."""
    import importlib.metadata as md

    owners = md.packages_distributions()
    assert all("sfs-cam" in owners.get(n, []) for n in ("sfs_base", "sfs", "cam", "drivers", "profiles", "sfs_cam"))
    assert _clashes(owners) == {}
    # the check is not blind: a distribution that also ships a 'cam' package shows
    assert _clashes({**owners, "cam": ["sfs-cam", "opencam"]}) == {"cam": ["opencam"]}


def test_no_module_imports_back_one_that_imports_it():
    """Not even inside a function or under TYPE_CHECKING: two modules that need each other
    are one concept split in two, or a shared type in the wrong place."""
    known = modules()
    uses = {n: {m for m in _ours(imports(n, p, top_level_only=False)) if m != n and not n.startswith(m + ".")}
            for n, p in known.items()}
    both = sorted({tuple(sorted((a, b))) for a, ms in uses.items() for b in ms if a in uses.get(b, set())})
    assert both == [], both


FAMILIES = ("drivers.grbl", "drivers.lihuiyu")


def test_device_families_stand_apart():
    """A GRBL module never uses a Lihuiyu one or the other way round; what both report in is
    drivers.device; the shop's worker reaches a device only through the registry."""
    bad = []
    for name, path in modules().items():
        mine = next((f for f in FAMILIES if name == f or name.startswith(f + ".")), None)
        for m in _ours(imports(name, path, top_level_only=False)):
            other = next((f for f in FAMILIES if m == f or m.startswith(f + ".")), None)
            if mine and other and other != mine:
                bad.append(f"{name} imports {m}")
            if name.startswith("drivers.shop") and other:
                bad.append(f"{name} imports {m}: the shop opens devices through drivers.registry")
    assert bad == [], bad


#: what telling a device family by its URL scheme or a profile's dialect looks like in source
FAMILY_TESTS = re.compile(r"""startswith\(\s*["'](?:usb|sim)://|["'](?:usb|sim)://["']\s+in\b|"""
                          r"""\.dialect\s*[!=]=|[!=]=\s*["'](?:lihuiyu-m2|grbl-1\.1|grblhal)["']""")


def test_only_the_registry_tells_device_families_apart():
    bad = [f"{name}:{k}: {line.strip()}" for name, path in modules().items() if name != "drivers.registry"
           for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1) if FAMILY_TESTS.search(line)]
    assert bad == [], "ask drivers.registry (url_family, dialect_family, is_simulated) instead:\n" + "\n".join(bad)
    # the check is not blind: the tests it replaced are caught
    for line in ('if url.startswith("usb://"):', "usb = machine.dialect == 'lihuiyu-m2'", 'if "sim://" in url:',
                 'if machine.dialect != "lihuiyu-m2":'):
        assert FAMILY_TESTS.search(line), line
