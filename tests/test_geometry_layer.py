"""The layer rule: care_kb.geometry imports only numpy and the standard library."""

import ast
import sys
from pathlib import Path

import care_kb.geometry

ALLOWED = {"numpy"} | set(sys.stdlib_module_names)


def test_geometry_imports_only_numpy_and_stdlib():
    package = Path(care_kb.geometry.__file__).parent
    files = sorted(package.glob("*.py"))
    assert files
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue  # relative imports stay inside the package
            for name in names:
                assert name.split(".")[0] in ALLOWED, f"{path.name} imports {name}"
