"""Requirement 4 of issue 34: no import circles and no upward arrow between the layers
assets -> tacsim -> tasks -> randomization -> policy -> experiments -> tacsim.cli (tests/layering.py)."""

import time
from pathlib import Path

from tests.layering import cycles, import_graph, layer, project_modules, upward_imports

ROOT = Path(__file__).resolve().parents[1]


def test_no_module_imports_a_higher_layer():
    up = upward_imports(import_graph(ROOT))
    assert not up, "imports of a higher layer (move the code down, or the caller up):\n" + "\n".join(
        f"  {m} (line {line}) imports {t}" for m, t, line in up)


def test_no_import_cycles():
    found = cycles(import_graph(ROOT))
    assert not found, "import cycles (move what both sides need into a module below them):\n" + "\n".join(
        "  " + " <-> ".join(c) for c in found)


def test_the_analysis_sees_function_local_relative_and_cli_imports(tmp_path):
    """The checker itself: a function-local upward import, a relative-import cycle and tacsim.cli as the top."""
    files = {
        "assets/__init__.py": "", "assets/a.py": "from . import b\n", "assets/b.py": "from .a import x\n",
        "tacsim/__init__.py": "", "tacsim/cli/__init__.py": "", "tacsim/cli/verb.py": "import experiments.run\n",
        "tasks/__init__.py": "", "tasks/t.py": "def f():\n    from randomization.r import g\n",
        "randomization/__init__.py": "", "randomization/r.py": "", "policy/__init__.py": "",
        "experiments/__init__.py": "", "experiments/run.py": "from tacsim.cli import verb\n",
    }
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    g = import_graph(tmp_path)
    assert cycles(g) == [["assets.a", "assets.b"], ["experiments.run", "tacsim.cli.verb"]]
    assert [(m, t) for m, t, _ in upward_imports(g)] == [("experiments.run", "tacsim.cli.verb"),
                                                         ("tasks.t", "randomization.r")]
    assert layer("tacsim.cli") > layer("experiments") > layer("tacsim.world")


def test_the_analysis_is_fast_and_reads_every_package():
    t0 = time.perf_counter()
    g = import_graph(ROOT)
    assert time.perf_counter() - t0 < 2.0
    assert set(g) == set(project_modules(ROOT)) and {"tacsim.cli.main", "tasks.env", "policy.common.training"} <= set(g)
