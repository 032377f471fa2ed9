"""Which files a stage's code is: the dpm modules its entry imports, followed through the
import statements themselves, so the code hash (dpm.provenance.code_hash) cannot drift from the
code: editing dpm/label/report.py reruns label_report, not label.
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
DATA_SUFFIXES = (".c", ".h", ".xml")  # non-Python code a package reads (the native kernels)


def _module_file(name: str, root: Path) -> Path | None:
    if name == "dpm":
        return root / "__init__.py"
    rel = Path(*name.split(".")[1:])
    for candidate in (root / rel / "__init__.py", root / rel.with_suffix(".py")):
        if candidate.is_file():
            return candidate
    return None


def _imported(name: str, path: Path, top_level_only: bool, root: Path) -> set[str]:
    """dpm modules named by `path`'s import statements (function-local ones too, unless
    `top_level_only`: a package's __init__ reached as a parent runs only its top level)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for module, level, names in _import_statements(path.read_text(), top_level_only):
        base = module
        if level:
            parent = package.split(".")[: len(package.split(".")) - level + 1]
            base = ".".join(parent + ([module] if module else []))
        if names is None:  # `import a.b`
            found.add(module)
            continue
        found.add(base)
        found |= {f"{base}.{alias}" for alias in names}  # `from pkg import mod`
    return {m for m in found if m.split(".")[0] == "dpm" and _module_file(m, root)}


@cache  # keyed by the text: the Snakefile hashes every stage, and most files reach many
def _import_statements(
    source: str, top_level_only: bool
) -> tuple[tuple[str, int, tuple[str, ...] | None], ...]:
    """(module, relative level, imported names or None for `import m`) of each import."""
    tree = ast.parse(source)
    nodes = tree.body if top_level_only else ast.walk(tree)
    out: list[tuple[str, int, tuple[str, ...] | None]] = []
    for node in nodes:
        if isinstance(node, ast.Import):
            out += [(alias.name, 0, None) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = tuple(alias.name for alias in node.names)
            out.append((node.module or "", node.level, names))
    return tuple(out)


@cache
def sources(module: str, root: Path = PACKAGE_DIR) -> tuple[Path, ...]:
    """Every file that importing and running `module` can execute or read: the dpm modules it
    imports, transitively, each one's parent packages, and the non-Python code (DATA_SUFFIXES)
    kept beside a package's modules outside any subpackage (dpm/pam/fast/native/)."""
    files: set[Path] = set()
    todo: list[tuple[str, bool]] = [(module, False)]
    seen: set[tuple[str, bool]] = set()
    while todo:
        name, top_only = todo.pop()
        path = _module_file(name, root)
        if (name, top_only) in seen or path is None:
            continue
        seen.add((name, top_only))
        files.add(path)
        todo += [(m, False) for m in _imported(name, path, top_only, root)]
        parts = name.split(".")
        todo += [(".".join(parts[:i]), True) for i in range(1, len(parts))]
        files |= _data_files(path.parent)
    return tuple(sorted(files))


@cache
def _data_files(package: Path) -> frozenset[Path]:
    out: set[Path] = set()
    for path in package.rglob("*"):
        if path.suffix not in DATA_SUFFIXES:
            continue
        inner = path.parent
        while inner != package and not (inner / "__init__.py").is_file():
            inner = inner.parent
        if inner == package:
            out.add(path)
    return frozenset(out)
