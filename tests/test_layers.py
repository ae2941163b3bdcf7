"""Import layers: the core (`pallet_suite`) stands alone, `pallet_suite.train` and `pallet_suite.hardware`
build on it, the CLI on top.

The layers, lowest first: the core <- `train`, `hardware` <- the CLI (`pallet_suite.cli`,
`pallet_suite.commands.*`, `pallet_suite.train.commands.*`). An import may only point down (or within
its own layer), which rules out cycles between the packages. Imports are read from the source, so
the lazy ones inside functions (which hide cycles from a plain import) count too. The folders
`train/` and `hardware/` sit at the repository's top level and install as `pallet_suite.train` and
`pallet_suite.hardware` (setup.py), so nothing may import them by their folder names.
"""
from __future__ import annotations

import ast
import subprocess
import sys
from importlib.util import resolve_name
from pathlib import Path
from typing import Iterator, NamedTuple

REPO = Path(__file__).resolve().parent.parent
FOLDERS = {"pallet_suite": "pallet_suite", "train": "pallet_suite.train", "hardware": "pallet_suite.hardware"}
SUBPACKAGES = ("train", "hardware")
CLI_MODULES = ("pallet_suite.cli", "pallet_suite.commands", "pallet_suite.train.commands")
# Which layers each layer may import from (besides itself).
ALLOWED = {"pallet_suite": set(), "train": {"pallet_suite"}, "hardware": {"pallet_suite"},
           "cli": {"pallet_suite", "train", "hardware"}}



class Import(NamedTuple):
    module: str  # the importing module
    target: str  # the imported module (as written; `from a import b` gives `a`)
    line: int
    module_level: bool  # runs when the module is imported (not inside a function)

    def __str__(self) -> str:
        return f"{self.module.replace('.', '/')}.py:{self.line} imports {self.target}"


def layer(module: str) -> str:
    if any(module == cli or module.startswith(cli + ".") for cli in CLI_MODULES):
        return "cli"
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "pallet_suite" and parts[1] in SUBPACKAGES else parts[0]


def _module_name(path: Path) -> str:
    folder, *parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join([FOLDERS[folder], *(parts[:-1] if parts[-1] == "__init__" else parts)])


def _walk(node: ast.AST, in_function: bool) -> Iterator[tuple[ast.AST, bool]]:
    for child in ast.iter_child_nodes(node):
        yield child, in_function
        yield from _walk(child, in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                                   ast.Lambda)))


def project_imports() -> list[Import]:
    """Every import of a project module by a project module."""
    found = []
    for folder in FOLDERS:
        for path in sorted((REPO / folder).rglob("*.py")):
            module = _module_name(path)
            parent = module if path.name == "__init__.py" else module.rpartition(".")[0]
            for node, in_function in _walk(ast.parse(path.read_text()), False):
                if isinstance(node, ast.Import):
                    targets = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom):
                    targets = [resolve_name("." * node.level + (node.module or ""), parent)]
                else:
                    continue
                found += [Import(module, t, node.lineno, not in_function) for t in targets
                          if t.split(".")[0] in FOLDERS]
    return found


def test_nothing_imports_train_or_hardware_by_its_folder_name():
    tests = [Import(str(path.relative_to(REPO).with_suffix("")), name, node.lineno, True)
             for path in sorted((REPO / "tests").rglob("*.py")) for node in ast.walk(ast.parse(path.read_text()))
             for name in ([a.name for a in node.names] if isinstance(node, ast.Import) else
                          [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])]
    stale = [i for i in project_imports() + tests if i.target.split(".")[0] in SUBPACKAGES]
    assert not stale, "import pallet_suite.train / pallet_suite.hardware instead:\n" + "\n".join(map(str, stale))


def test_core_modules_do_not_import_train_or_hardware_at_module_level():
    bad = [i for i in project_imports() if layer(i.module) == "pallet_suite" and i.module_level
           and layer(i.target) in ("train", "hardware")]
    assert not bad, "\n".join(map(str, bad))


def test_imports_only_point_down_the_layers():
    crossing = [i for i in project_imports() if layer(i.target) != layer(i.module)
                and layer(i.target) not in ALLOWED[layer(i.module)]]
    assert not crossing, "imports against the layers:\n" + "\n".join(map(str, crossing))


def test_importing_pallet_suite_pulls_neither_torch_nor_robosuite():
    heavy = ("torch", "stable_baselines3", "sb3_contrib", "robosuite", "cv2", "can", "canopen", "h5py",
             "pallet_suite.train", "pallet_suite.hardware")
    probe = ("import sys, pallet_suite, pallet_suite.cli, pallet_suite.scenario; "
             f"print(' '.join(m for m in {heavy!r} if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=REPO, check=True)
    assert done.stdout.split() == []
