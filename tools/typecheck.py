"""Run mypy on the installed layout of rwsteer.

The repository keeps the user's layout (``models/``, ``design/``, ``studies/`` at the
top, installed as ``rwsteer.models`` ...). mypy maps files to modules by folder, so
this script builds a throw-away tree of symbolic links that has the installed layout
(``rwsteer/models`` -> ``../models`` ...) and checks that, plus the tests and
benchmarks, with the project's mypy configuration.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from layout import ROOT, build_tree


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="rwsteer-mypy-") as tmp:
        pkg = build_tree(Path(tmp))
        env = dict(os.environ, MYPYPATH=tmp)
        targets = [str(pkg)] + [
            str(ROOT / d) for d in ("tests", "benchmarks", "tools") if any((ROOT / d).glob("*.py"))
        ]
        cmd = [
            sys.executable,
            "-m",
            "mypy",
            "--config-file",
            str(ROOT / "pyproject.toml"),
            "--cache-dir",
            str(ROOT / ".mypy_cache"),
            *targets,
        ]
        return subprocess.call(cmd, env=env, cwd=ROOT)


if __name__ == "__main__":
    sys.exit(main())
