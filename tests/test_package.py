"""The package as a library: its public names, and what it does without a build."""
from __future__ import annotations

import ast
import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

import sedtrans

PACKAGE = Path(sedtrans.__file__).parent
#: The campaign tools, which leave the package (their own helpers own their names).
TOOLS = {"bench", "stress", "peer"}
MODULES = sorted(p.stem for p in PACKAGE.glob("*.py") if p.stem not in TOOLS | {"__init__"})


def _public_definitions(path: Path) -> list[str]:
    """The functions, classes and UPPER_CASE constants a module defines at its top level."""
    names = []
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.append(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names += [t.id for t in targets if isinstance(t, ast.Name) and t.id.isupper()]
    return [n for n in dict.fromkeys(names) if not n.startswith("_")]


@pytest.mark.parametrize("name", MODULES)
def test_all_lists_every_public_definition_and_only_names_that_exist(name):
    module = importlib.import_module(f"sedtrans.{name}")
    listed = getattr(module, "__all__", None)
    assert listed is not None, f"sedtrans.{name} has no __all__"
    assert len(listed) == len(set(listed)), f"sedtrans.{name}.__all__ lists a name twice"
    missing = [n for n in _public_definitions(PACKAGE / f"{name}.py") if n not in listed]
    assert not missing, f"sedtrans.{name}.__all__ lacks {missing}"
    absent = [n for n in listed if not hasattr(module, n)]
    assert not absent, f"sedtrans.{name}.__all__ names {absent}, which it does not have"


def _python(code: str, **env) -> subprocess.CompletedProcess:
    full = {k: v for k, v in os.environ.items() if k not in ("SEDTRANS_LIBRANS", "CXX")}
    full.update(env)
    return subprocess.run([sys.executable, "-c", code], env=full, capture_output=True, text=True, timeout=300)


def test_scenes_results_and_analysis_import_without_a_build(tmp_path):
    """The native library is loaded on first use: with none where it should be, the modules a
    notebook or a laptop needs import, and the first use names what is missing."""
    missing = tmp_path / "no-build" / "librans_column.so"
    proc = _python("import sedtrans.scene, sedtrans.analysis, sedtrans.results, sedtrans.paper, sedtrans.figures, "
                   "sedtrans.identity, sedtrans.sweep, sedtrans.cli\n"
                   "from sedtrans.scene import Scene\n"
                   "s = Scene(density_ratio=2.0, shields=0.3, length=120.0)\n"
                   "print(s.label, s.n_grains)\n"
                   "s.validate()\n", SEDTRANS_LIBRANS=str(missing))
    assert proc.stdout.split() == ["s2_shields0.3_Re10", "1236"]
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines()[-1] == (f"sedtrans.column.ColumnError: column solver library not found "
                                                    f"at {missing} (set by $SEDTRANS_LIBRANS)")


def test_without_a_build_the_solver_is_compiled_into_the_cache(tmp_path):
    """Without build/librans_column.so (and no $SEDTRANS_LIBRANS) the first use compiles the
    solver's two sources into the user cache, once; the scene then validates, with the same
    fix defaults as the build's library."""
    from sedtrans import column
    code = ("from pathlib import Path\n"
            "import sedtrans.paths as paths\n"
            "paths.build_dir = lambda: Path('/nonexistent-build')\n"
            "from sedtrans import column\n"
            "from sedtrans.scene import Scene\n"
            "Scene(density_ratio=2.0, shields=0.3).validate()\n"
            "print(sorted(column.FIX_DEFAULTS.items()))\n")
    cache = tmp_path / "cache"
    first = _python(code, SEDTRANS_CACHE=str(cache))
    assert first.returncode == 0, first.stderr
    built = list((cache / "solver").glob("librans_column-*.so"))
    assert len(built) == 1 and "compiling the column solver into" in first.stderr
    assert first.stdout.strip() == str(sorted(column.FIX_DEFAULTS.items()))
    again = _python(code, SEDTRANS_CACHE=str(cache))
    assert again.returncode == 0 and "compiling" not in again.stderr     # found in the cache
    assert list((cache / "solver").glob("librans_column-*.so")) == built


def test_without_a_build_or_a_compiler_the_error_names_both(tmp_path):
    code = ("from pathlib import Path\n"
            "import sedtrans.paths as paths\n"
            "paths.build_dir = lambda: Path('/nonexistent-build')\n"
            "from sedtrans import column\n"
            "column.FIX_DEFAULTS\n")
    proc = _python(code, SEDTRANS_CACHE=str(tmp_path), CXX=str(tmp_path / "no-such-compiler"))
    assert proc.returncode == 1
    assert ("ColumnError: column solver library not found at /nonexistent-build/librans_column.so, and no C++ "
            "compiler to build it (looked for $CXX, c++ and g++)") in proc.stderr
