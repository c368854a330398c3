"""Checks that public functions follow the kit's numpydoc docstring style.

numpydoc's own validator (``numpydoc.validate``) needs Sphinx and imports every object; the kit
asks for less, so this reads the source with :mod:`ast` and checks the two sections we require:
``Parameters`` naming every argument of the signature, and ``Returns`` (or ``Yields``) whenever the
function returns a value.

Public means: a module-level function, or a method of a module-level class, whose name (and whose
class's name) does not start with ``_``; properties, overloads and dunder methods are left out.

Run ``python -m tests.support.docstyle [PATH ...]`` to list what is missing (default: the package).
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[2] / "zisvfm_lite"
_UNDERLINE = re.compile(r"^\s*-{3,}\s*$")
_SKIP_DECORATORS = {"property", "overload", "cached_property", "setter", "deleter"}


def _sections(doc: str) -> dict[str, list[str]]:
    """Split a numpydoc docstring into its underlined sections."""
    lines = doc.splitlines()
    sections: dict[str, list[str]] = {}
    current = None
    for i, line in enumerate(lines):
        if i + 1 < len(lines) and _UNDERLINE.match(lines[i + 1]) and line.strip():
            current = line.strip()
            sections[current] = []
            continue
        if _UNDERLINE.match(line):
            continue
        if current is not None:
            sections[current].append(line)
    return sections


def _documented_names(body: list[str]) -> set[str]:
    """Names of the entries of a Parameters section (``name : type`` or ``a, b : type``)."""
    indents = [len(x) - len(x.lstrip()) for x in body if x.strip()]
    if not indents:
        return set()
    base = min(indents)
    names: set[str] = set()
    for line in body:
        if line.strip() and len(line) - len(line.lstrip()) == base:
            head = line.split(" : ")[0].strip().rstrip(":")
            names.update(n.strip().lstrip("*") for n in head.split(","))
    return names


def _returns_value(func: ast.AST) -> bool:
    """Whether ``func`` itself (not a nested function) returns a value or yields."""
    stack = list(ast.iter_child_nodes(func))
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue
        if isinstance(node, (ast.Yield, ast.YieldFrom)):
            return True
        if isinstance(node, ast.Return) and node.value is not None:
            if not (isinstance(node.value, ast.Constant) and node.value.value is None):
                return True
        stack.extend(ast.iter_child_nodes(node))
    return False


def _decorator_names(func) -> set[str]:
    names = set()
    for d in func.decorator_list:
        target = d.func if isinstance(d, ast.Call) else d
        names.add(target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", ""))
    return names


def _public_functions(tree: ast.Module):
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not node.name.startswith("_"):
            yield node.name, node
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            for item in node.body:
                if (isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef))
                        and not item.name.startswith("_")
                        and not _decorator_names(item) & _SKIP_DECORATORS):
                    yield f"{node.name}.{item.name}", item


def problems(path: Path) -> list[str]:
    """What is missing from the docstrings of the public functions in one file."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = []
    for name, func in _public_functions(tree):
        where = f"{path}:{func.lineno} {name}"
        doc = ast.get_docstring(func)
        if not doc:
            found.append(f"{where}: no docstring")
            continue
        sections = _sections(doc)
        args = [a.arg for a in func.args.posonlyargs + func.args.args + func.args.kwonlyargs]
        args += [a.arg for a in (func.args.vararg, func.args.kwarg) if a is not None]
        args = [a for a in args if a not in ("self", "cls")]
        if args:
            if "Parameters" not in sections:
                found.append(f"{where}: no Parameters section")
            else:
                missing = [a for a in args if a not in _documented_names(sections["Parameters"])]
                if missing:
                    found.append(f"{where}: Parameters lacks {', '.join(missing)}")
        if _returns_value(func) and not {"Returns", "Yields"} & sections.keys():
            found.append(f"{where}: no Returns section")
    return found


def main(argv: list[str]) -> int:
    paths = [Path(p) for p in argv] or [PACKAGE_DIR]
    files = sorted({f for p in paths for f in ([p] if p.is_file() else p.rglob("*.py"))})
    found = [line for f in files for line in problems(f)]
    print("\n".join(found))
    print(f"{len(found)} problem(s) in {len(files)} file(s)", file=sys.stderr)
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
