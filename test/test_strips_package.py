"""svip.strips lies below svip.skills and svip.planning: none of its modules imports either,
at the top or inside a function."""

from __future__ import annotations

import ast
from pathlib import Path

import svip.strips

ABOVE = ("svip.skills", "svip.planning")


def test_the_strips_package_imports_neither_skills_nor_planning() -> None:
    folder = Path(svip.strips.__file__).parent
    modules = sorted(folder.glob("*.py"))
    assert {m.stem for m in modules} >= {"task", "grounding", "relaxation", "search"}
    found = []
    for module in modules:
        for node in ast.walk(ast.parse(module.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                assert node.level == 0, f"{module.name}: a relative import"
                names = [node.module or ""]
            else:
                continue
            found += [(module.name, n) for n in names if n == "svip" or n.startswith(ABOVE)]
    assert not found
