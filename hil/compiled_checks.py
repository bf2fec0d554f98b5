"""What mypyc would compile wrongly, found in the sources before a build (:mod:`hil.compiled`).

Both were found by running the whole suite on a compiled tree:

* class keywords: ``class S(msgspec.Struct, frozen=True, tag=True)`` compiled loses
  ``frozen`` and ``tag`` without a word (a tagged union of structs then fails to build);
* an interpreted class that subclasses a compiled one fails at import ("interpreted classes
  cannot inherit from compiled").
"""

from __future__ import annotations

import ast
from collections.abc import Sequence
from pathlib import Path


def class_keywords(source: str, name: str = "<module>") -> list[str]:
    """Classes of ``source`` declared with class keywords (``class S(msgspec.Struct,
    frozen=True)``): mypyc drops those keywords, so a module that has one is never compiled
    (its structs would lose ``frozen``/``tag``). ``["name:line Class(kw=…)"]``."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ClassDef) and node.keywords:
            kws = ", ".join(f"{k.arg}=…" for k in node.keywords)
            out.append(f"{name}:{node.lineno} {node.name}({kws})")
    return out


def interpreted_subclasses(
    root: Path, modules: Sequence[str], packages: Sequence[str], extra: Sequence[Path] = ()
) -> list[str]:
    """Classes outside ``modules`` (in ``packages`` under ``root``, and in the ``extra``
    folders, e.g. the tests) that subclass a class of a compiled module: mypyc refuses those
    at import ("interpreted classes cannot inherit from compiled").
    ``["path:line Class(Base from module)"]``; bases resolved through ``from m import X``."""
    compiled: dict[str, set[str]] = {}
    for m in modules:
        tree = ast.parse((root / (m.replace(".", "/") + ".py")).read_text())
        compiled[m] = {n.name for n in tree.body if isinstance(n, ast.ClassDef)}
    files = [p for pkg in packages for p in sorted((root / pkg).rglob("*.py"))]
    files += [p for d in extra for p in sorted(d.rglob("*.py"))]
    out = []
    for path in files:
        rel = path.relative_to(root) if path.is_relative_to(root) else path
        if rel.with_suffix("").as_posix().replace("/", ".") in compiled:
            continue
        tree = ast.parse(path.read_text())
        origin: dict[str, str] = {}  # local name -> compiled module it was imported from
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module in compiled:
                for a in node.names:
                    if a.name in compiled[node.module]:
                        origin[a.asname or a.name] = node.module
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                for b in node.bases:
                    base = b.value if isinstance(b, ast.Subscript) else b
                    if isinstance(base, ast.Name) and base.id in origin:
                        out.append(f"{rel}:{node.lineno} {node.name}({base.id} from "
                                   f"{origin[base.id]})")  # fmt: skip
    return out
