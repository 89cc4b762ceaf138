"""The project modules a source file imports, from its import statements (no import runs)."""
from __future__ import annotations

import ast
from pathlib import Path


def project_imports(source: Path, root: Path) -> list[str]:
    """Files under ``root`` (relative, ``/``-separated) of the modules ``source`` imports:
    ``import a.b`` and ``from a.b import c`` name ``a/b.py`` and, when ``c`` is a module,
    ``a/b/c.py``; names that are not files under ``root`` (the standard library, third
    parties, packages' ``__init__``) are left out."""
    names: list[str] = []
    for node in ast.walk(ast.parse(source.read_text(), filename=str(source))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names += [node.module, *(f"{node.module}.{alias.name}" for alias in node.names)]
        elif isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
    files = (f"{name.replace('.', '/')}.py" for name in names)
    return list(dict.fromkeys(file for file in files if (root / file).is_file()))
