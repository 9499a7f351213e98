"""The plunit tests of the Prolog side, one swipl process per test file.

Each `kb/prolog/<module>.plt` tests the module `<module>.pl` beside it (the files
plunit's `load_test_files/1` would find); `kb_testing.plt`, which has no module, is
the helpers they include.  A test file passes when all its tests pass and loading
it printed no error or warning (a syntax error would otherwise drop a test
silently); otherwise the failure shows plunit's output.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

PROLOG_DIR = Path(__file__).resolve().parent.parent / "kb" / "prolog"
TEST_FILES = sorted(p for p in PROLOG_DIR.glob("*.plt") if p.with_suffix(".pl").exists())

GOAL = "load_files('{name}'), (run_tests -> true ; halt(1))"


def test_every_module_with_behaviour_has_its_test_file():
    # the term files, the core and its parts; kb_api and the store are covered by
    # the Python suites through the bridge
    tested = {p.stem for p in TEST_FILES}
    for module in ("kb_eval", "kb_scope", "kb_whitelist", "kb_builtins", "kb_swrl",
                   "kb_owl", "kb_class_expr", "kb_memo", "kb_ctx", "kb_term_triple",
                   "kb_term_temporal", "kb_term_activity", "kb_term_terminology",
                   "kb_term_verification", "kb_term_plan", "kb_focus"):
        assert module in tested, f"{module}.plt is missing"


@pytest.mark.parametrize("plt", TEST_FILES, ids=[p.name for p in TEST_FILES])
def test_plunit(plt: Path):
    swipl = shutil.which("swipl")
    assert swipl, "swipl is not on the PATH (make install puts it there)"
    run = subprocess.run(
        [swipl, "-f", "none", "--on-error=status", "--on-warning=status", "-q",
         "-g", GOAL.format(name=plt.name), "-t", "halt"],
        cwd=PROLOG_DIR, capture_output=True, text=True, timeout=300,
    )
    if run.returncode != 0:
        pytest.fail(f"{plt.name}: swipl exited with {run.returncode}\n"
                    f"{run.stdout}{run.stderr}", pytrace=False)


# Loads the modules without autoloading, lists what they call and nothing defines, and names
# each of those a library would have autoloaded (the rest are language terms the evaluator
# interprets, never called).
UNDEFINED_GOAL = """
set_prolog_flag(autoload, false), load_files('kb_api.pl'), use_module(library(check)), use_module(library(lists)),
assertz((user:message_hook(check(undefined_procedures, Grouped), _, _) :-
    forall(member((M:(N/A))-_, Grouped),
           ( '$in_library'(N, A, Library) -> format("~w:~w/~w from ~w~n", [M, N, A, Library]) ; true )))),
list_undefined
"""


def test_the_modules_import_every_library_predicate_they_call():
    # An autoload runs inside whichever ask first needs the predicate, under its time limit;
    # a limit that fires midway leaves the library half loaded and the next ask failing with
    # "Unknown procedure" (seen once under load for kb_api's pairs_keys_values/3).
    swipl = shutil.which("swipl")
    assert swipl, "swipl is not on the PATH (make install puts it there)"
    run = subprocess.run([swipl, "-f", "none", "-q", "-g", UNDEFINED_GOAL, "-t", "halt"],
                         cwd=PROLOG_DIR, capture_output=True, text=True, timeout=300)
    autoloaded = [line for line in run.stdout.splitlines() if " from " in line]
    assert run.returncode == 0, run.stdout + run.stderr
    assert not autoloaded, "imported by autoload only:\n" + "\n".join(autoloaded)
