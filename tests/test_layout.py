"""The house's rules, read from the source with ast: the layers import only downwards, no
import circle, function-local imports only where a reason is written down, no symlinks, and
nothing points outside the repository."""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PROJECT = ("vbi_kernels", "fmus", "master", "vbi_cosim")
#: what each layer may import of the project (the kernels only themselves, relatively)
ALLOWED = {
    "vbi_kernels": {"vbi_kernels"},
    "fmus": {"vbi_kernels", "fmus"},
    "master": {"vbi_kernels", "fmus.build", "master"},
    "vbi_cosim": {"vbi_kernels", "master", "vbi_cosim"},
}
#: the only function-local imports, each with its reason
LOCAL_IMPORTS = {
    ("vbi_cosim/figures.py", "matplotlib"): "the backend is chosen before pyplot loads, only when drawing",
    ("vbi_cosim/figures.py", "matplotlib.pyplot"): "likewise",
    ("vbi_cosim/sweep.py", "distributed"): "optional: the 'dask' extra",
    ("fmus/build.py", "fcntl"): "POSIX only",
    ("vbi_kernels/bridge/roughness.py", "scipy.interpolate"): "at module level it crashes an embedded "
                                                              "interpreter at unload (docs/pitfalls.md)",
}


def sources():
    for package in PROJECT:
        folder = ROOT / ("fmus" if package == "fmus" else package)
        yield from sorted(p for p in folder.rglob("*.py") if "__pycache__" not in p.parts)


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports(path: Path):
    """(imported module, line, function-local?) of every import in ``path``, relative ones resolved."""
    tree = ast.parse(path.read_text(), str(path))
    here = module_name(path).split(".")
    package = here if path.name == "__init__.py" else here[:-1]
    local = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            local.update(id(n) for n in ast.walk(node) if isinstance(n, (ast.Import, ast.ImportFrom)))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno, id(node) in local
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
                if node.module is None:   # from . import x: the submodules
                    for alias in node.names:
                        yield f"{name}.{alias.name}", node.lineno, id(node) in local
                    continue
            else:
                name = node.module
            yield name, node.lineno, id(node) in local


def layer(name: str) -> str | None:
    top = name.split(".")[0]
    return top if top in PROJECT else None


def test_layers_import_only_downwards():
    wrong = []
    for path in sources():
        own = layer(module_name(path))
        for name, line, _ in imports(path):
            target = layer(name)
            if target is None:
                continue
            if not any(name == a or name.startswith(a + ".") for a in ALLOWED[own]):
                wrong.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    assert wrong == []


def test_kernels_use_relative_imports_and_numpy_scipy_only():
    """Each FMU bundles a copy of vbi_kernels under another name: an absolute import of
    vbi_kernels inside it would reach the project's copy."""
    third_party = set()
    for path in (ROOT / "vbi_kernels").rglob("*.py"):
        for name, line, _ in imports(path):
            top = name.split(".")[0]
            if top not in sys.stdlib_module_names and top != "vbi_kernels":
                third_party.add(top)
        text = path.read_text()
        assert "import vbi_kernels" not in text and "from vbi_kernels" not in text, path
    assert third_party <= {"numpy", "scipy"}


def test_no_import_circle():
    graph = {}
    for path in sources():
        me = module_name(path)
        graph[me] = {n for n, _, is_local in imports(path) if layer(n) and not is_local}
    modules = set(graph)

    def resolve(name):   # 'pkg.mod.Name' -> the module it lives in
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name

    edges = {m: {resolve(n) for n in targets} - {"", m} for m, targets in graph.items()}
    state, cycles = {}, []

    def visit(m, stack):
        state[m] = "open"
        for n in sorted(edges[m]):
            if state.get(n) == "open":
                cycles.append(stack[stack.index(n):] + [n])
            elif n not in state:
                visit(n, stack + [n])
        state[m] = "done"

    for m in sorted(edges):
        if m not in state:
            visit(m, [m])
    # a package's __init__ importing its own submodules is not a circle of the layout
    cycles = [c for c in cycles if not all(x.startswith(c[0]) for x in c)]
    assert cycles == []


def test_function_local_imports_only_with_a_reason():
    found = set()
    for path in sources():
        rel = str(path.relative_to(ROOT))
        for name, line, is_local in imports(path):
            if is_local:
                found.add((rel, name))
    assert found <= set(LOCAL_IMPORTS), sorted(found - set(LOCAL_IMPORTS))


def tracked_files():
    try:
        out = subprocess.run(["git", "ls-files", "-s"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [line.split(maxsplit=3) for line in out.splitlines()]


def test_no_symlinks_in_the_repository():
    links = [entry[3] for entry in tracked_files() if entry[0] == "120000"]
    assert links == []


def test_nothing_points_outside_the_repository():
    """The product stands alone: no file names a folder beside the checkout."""
    markers = ("../" + "shared", "NOTES" + ".md", "/work/" + "proto")
    hits = []
    for *_, rel in tracked_files():
        path = ROOT / rel
        if path.suffix in (".py", ".md", ".toml", ".txt", ".c", ".h", ".csv", "") and path.is_file():
            text = path.read_text(errors="replace")
            hits += [f"{rel}: {m}" for m in markers if m in text]
    assert hits == []
