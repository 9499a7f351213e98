"""Builds tracekb.kb.engine._swipl, the C side of the Prolog bridge, against the installed SWI-Prolog.

Everything else about the package is in pyproject.toml; this file exists only
because the extension's include and library directories come from `swipl`.
"""

import re
import shutil
import subprocess
from pathlib import Path

from setuptools import Extension, setup


def swipl_variables() -> dict[str, str]:
    """`swipl --dump-runtime-variables` as a dict (PLBASE, PLLIBSWIPL, ...)."""
    swipl = shutil.which("swipl")
    if swipl is None:
        raise SystemExit("tracekb: SWI-Prolog (swipl) is not installed; `make install` installs it")
    text = subprocess.run([swipl, "--dump-runtime-variables"], capture_output=True,
                          text=True, check=True).stdout
    return dict(re.findall(r'^(\w+)="(.*)";$', text, re.MULTILINE))


variables = swipl_variables()
library_dir = str(Path(variables["PLLIBSWIPL"]).parent)

setup(
    ext_modules=[
        Extension(
            "tracekb.kb.engine._swipl",
            sources=["kb/engine/_swipl.c"],
            include_dirs=[str(Path(variables["PLBASE"]) / "include")],
            library_dirs=[library_dir],
            runtime_library_dirs=[library_dir],
            libraries=["swipl"],
        )
    ]
)
