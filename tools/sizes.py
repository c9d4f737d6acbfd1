"""Line counts of the package's largest modules and longest functions.

Usage: ``python tools/sizes.py [package folder] [rows]``. A function is
counted twice: from ``def`` to its last line, and its body without the
docstring (the developers' guide asks for about 80 lines at most).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path


def _body_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    stmts = node.body
    first = stmts[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) \
            and isinstance(first.value.value, str):
        stmts = stmts[1:]
    return 0 if not stmts else stmts[-1].end_lineno - stmts[0].lineno + 1


def main(root: Path, rows: int) -> None:
    modules, whole, body = [], [], []
    for path in sorted(root.glob("*.py")):
        text = path.read_text(encoding="utf-8")
        modules.append((len(text.splitlines()), path.name))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                where = f"{path.name}:{node.lineno} {node.name}"
                whole.append((node.end_lineno - node.lineno + 1, where))
                body.append((_body_lines(node), where))
    for title, items in (("largest modules (lines)", modules),
                         ("longest functions (lines, def to end)", whole),
                         ("longest function bodies (lines, no docstring)", body)):
        print(title)
        for n, name in sorted(items, reverse=True)[:rows]:
            print(f"  {n:5d}  {name}")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "fosp_utils"),
         int(sys.argv[2]) if len(sys.argv) > 2 else 10)
