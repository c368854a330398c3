"""The size and layering figures of the package (issue 26): ``python -m tests.package_figures [PACKAGE]``.

Prints code lines (without docstrings, comments and blank lines), statements, modules, functions
over 60 lines, imports of the package's own modules made inside functions, and the import circles
among its modules counting those inner imports too.
"""
from __future__ import annotations

import ast
import io
import sys
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _docstring_lines(tree: ast.AST) -> set[int]:
    lines = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and body and \
                isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) and \
                isinstance(body[0].value.value, str):
            lines.update(range(body[0].lineno, body[0].end_lineno + 1))
    return lines


def code_lines(source: str, tree: ast.AST) -> int:
    """Lines holding a token other than a comment, outside docstrings."""
    skip, lines = _docstring_lines(tree), set()
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type not in (tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT,
                              tokenize.ENDMARKER):
            lines.update(n for n in range(token.start[0], token.end[0] + 1) if n not in skip)
    return len(lines)


def module_name(path: Path, package: Path) -> str:
    parts = path.relative_to(package.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def own_imports(tree: ast.AST, name: str, is_package: bool, modules) -> list[tuple[set, bool]]:
    """For each import statement of the package's own modules: (the modules it loads, inside a function?).

    ``from package import name`` loads ``package.name`` when that is a module, ``package`` otherwise.
    """
    top = name.split(".")[0]
    base = name.split(".") if is_package else name.split(".")[:-1]
    inner = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
             for n in ast.walk(f) if n is not f}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                root = base[:len(base) - node.level + 1]
                module = ".".join(root + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module != top and not module.startswith(top + "."):
                continue
            loaded = {f"{module}.{a.name}" if f"{module}.{a.name}" in modules else module for a in node.names}
        elif isinstance(node, ast.Import):
            loaded = {a.name for a in node.names if a.name == top or a.name.startswith(top + ".")}
            if not loaded:
                continue
        else:
            continue
        found.append((loaded, id(node) in inner))
    return found


def figures(package: Path) -> dict:
    """The figures of ``package`` (a folder), as printed by :func:`main`."""
    modules = {}
    for path in sorted(package.rglob("*.py")):
        source = path.read_text()
        modules[module_name(path, package)] = (path, source, ast.parse(source))
    code = statements = long_functions = inner_imports = 0
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, (path, source, tree) in modules.items():
        code += code_lines(source, tree)
        statements += sum(isinstance(n, ast.stmt) for n in ast.walk(tree))
        long_functions += sum(isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and
                              n.end_lineno - n.lineno + 1 > 60 for n in ast.walk(tree))
        for loaded, inside in own_imports(tree, name, path.name == "__init__.py", modules):
            inner_imports += inside
            graph[name].update(m for m in loaded if m in modules and m != name)
    return {"code lines": code, "statements": statements, "modules": len(modules),
            "functions over 60 lines": long_functions, "own imports inside functions": inner_imports,
            "import circles": _circles(graph)}


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected groups of more than one module (Tarjan's algorithm), each sorted."""
    index, low, stack, on, found, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    sys.setrecursionlimit(10000)
    for v in graph:
        if v not in index:
            visit(v)
    return sorted(found)


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    package = Path(args[0]) if args else ROOT / "zisvfm_lite"
    for key, value in figures(package).items():
        if key == "import circles":
            print(f"{key}: {len(value)}")
            for group in value:
                print("  " + " <-> ".join(group))
        else:
            print(f"{key}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
