"""Check the import architecture with import-linter (``make test`` runs it).

Contracts (in ``[tool.importlinter]`` of pyproject.toml): the layers
``cli`` → ``studies`` / ``testing`` → ``design`` → ``models`` → base modules with no
upward import, and no import cycle between sibling modules at any depth. Function-local
(lazy) imports count; only imports under ``if TYPE_CHECKING:``, which never run, are
left out. import-linter finds modules by folder, so it reads the installed layout
built by :func:`layout.build_tree`.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from layout import ROOT, build_tree


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="rwsteer-imports-") as tmp:
        build_tree(Path(tmp))
        env = dict(os.environ, PYTHONPATH=tmp)
        exe = Path(sys.executable).with_name("lint-imports")
        cmd = [str(exe), str(ROOT / "pyproject.toml"), "--no-cache"]
        return subprocess.call(cmd, env=env, cwd=tmp)


if __name__ == "__main__":
    sys.exit(main())
