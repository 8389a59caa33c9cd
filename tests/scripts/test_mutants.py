"""`make mutants` still has what it needs (issue 34 requirement 5), without running a mutant: every
test a mutant names exists and is collected by the pytest invocation `make test` uses (the Makefile's
test recipe and PYTEST_ARGS default, setup.cfg's [tool:pytest]), every module it mutates exists, and
every source snippet it replaces occurs exactly once (scripts/mutants.py refuses the mutant otherwise).

Collection is restricted to the mutants' test files by tests/scripts/collect_only_files.py, so it costs
seconds instead of importing the whole suite; pytest's own rules still decide what is collected."""

import importlib.util
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _mutants():
    spec = importlib.util.spec_from_file_location("_tacsim_mutants_list", ROOT / "scripts" / "mutants.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look the module up while it runs
    spec.loader.exec_module(mod)
    return mod.MUTANTS


MUTANTS = _mutants()


def make_test_pytest_args(makefile: Path = ROOT / "Makefile") -> list[str]:
    """The arguments `make test` gives pytest: its recipe's `-m pytest ...` with PYTEST_ARGS's default.

    Raises:
        AssertionError: the recipe has no pytest line, or a variable this cannot resolve.
    """
    text = makefile.read_text()
    recipe = re.search(r"^test:.*\n((?:\t.*\n?)+)", text, re.M)
    assert recipe, "the Makefile has no `test:` target with a recipe"
    line = next((ln for ln in recipe.group(1).splitlines() if "-m pytest" in ln), None)
    assert line, "the Makefile's test recipe does not run `-m pytest`"
    args = line.split("-m pytest", 1)[1]
    default = re.search(r"^PYTEST_ARGS\s*[?:]?=\s*(.*)$", text, re.M)
    args = args.replace("$(PYTEST_ARGS)", default.group(1) if default else "")
    assert "$(" not in args, f"the test recipe uses a variable this test cannot resolve: {line.strip()}"
    return shlex.split(args)


def _collected(files: list[str], tmp_path: Path) -> set[str]:
    out = tmp_path / "collected.txt"
    env = dict(os.environ, TACSIM_COLLECT_ONLY_FILES=os.pathsep.join(files), TACSIM_COLLECT_IDS=str(out),
               OMP_NUM_THREADS="1")
    env.pop("TACSIM_MUTANT", None)
    cmd = [sys.executable, "-m", "pytest", *make_test_pytest_args(), "-p", "tests.scripts.collect_only_files",
           "-p", "no:cacheprovider", "--collect-only"]
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode in (0, 5) and out.is_file(), (f"collection failed (exit {r.returncode}):\n"
                                                      f"{r.stdout[-3000:]}{r.stderr[-2000:]}")
    return set(out.read_text().split("\n")) - {""}


def _matches(test: str, ids: set[str]) -> list[str]:
    """The collected ids a mutant's test names: itself, its parametrizations, or a whole file's tests."""
    return [i for i in ids if i == test or i.startswith(test + "[") or i.startswith(test + "::")]


def test_the_make_test_arguments_are_read_from_the_makefile(tmp_path):
    mk = tmp_path / "Makefile"
    mk.write_text("PYTEST_ARGS ?= -m 'not slow'\ntest:\n\t@bash x.sh\n\t@$(PY) -m pytest -q $(PYTEST_ARGS)\n")
    assert make_test_pytest_args(mk) == ["-q", "-m", "not slow"]
    assert "-q" in make_test_pytest_args()


def test_every_mutants_tests_are_collected_by_make_test(tmp_path):
    tests = sorted({t for m in MUTANTS for t in m.tests})
    files = sorted({t.split("::")[0] for t in tests})
    missing_files = [f for f in files if not (ROOT / f).is_file()]
    assert not missing_files, f"mutants name test files that do not exist: {missing_files}"
    ids = _collected(files, tmp_path)
    lost = {m.name: [t for t in m.tests if not _matches(t, ids)] for m in MUTANTS}
    lost = {k: v for k, v in lost.items() if v}
    assert not lost, "tests named by mutants that `make test` does not collect:\n" + "\n".join(
        f"  {k}: {', '.join(v)}" for k, v in lost.items())


@pytest.mark.parametrize("mutant", MUTANTS, ids=lambda m: m.name)
def test_every_mutant_targets_an_existing_module_and_snippet(mutant):
    base = ROOT / Path(*mutant.module.split("."))
    path = base.with_suffix(".py") if base.with_suffix(".py").is_file() else base / "__init__.py"
    assert path.is_file(), f"{mutant.name}: module {mutant.module} not found"
    assert mutant.patch is not None or mutant.replace, f"{mutant.name}: neither a patch nor a replacement"
    src = path.read_text()
    for old, _new in mutant.replace:
        assert src.count(old) == 1, f"{mutant.name}: {old!r} occurs {src.count(old)} times in {path.name}, not once"
