"""The installed layout of rwsteer as a tree of symbolic links (for static tools).

The repository keeps the user's layout (``models/``, ``design/``, ``studies/`` at the
top, installed as ``rwsteer.models`` ...; see ``[tool.setuptools.package-dir]``).
Tools that map files to modules by folder (mypy, griffe, grimp/import-linter) read a
throw-away tree that has the installed layout: ``rwsteer/<entry>`` -> ``src/rwsteer/<entry>``
and ``rwsteer/models`` -> ``models`` and so on.
"""

from __future__ import annotations

import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MAPPED = {"models": "models", "design": "design", "studies": "studies"}
"""Sub-package name -> folder at the repository top."""


def build_tree(tree: Path, root: Path = ROOT) -> Path:
    """(Re)create the mirrored source tree under ``tree``; return its package folder."""
    package = tree / "rwsteer"
    if package.exists():
        shutil.rmtree(package)
    package.mkdir(parents=True)
    for entry in sorted((root / "src" / "rwsteer").iterdir()):
        if entry.name != "__pycache__":
            (package / entry.name).symlink_to(entry)
    for name, folder in MAPPED.items():
        (package / name).symlink_to(root / folder, target_is_directory=True)
    return package
