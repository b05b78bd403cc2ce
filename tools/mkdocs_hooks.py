"""MkDocs hook: give mkdocstrings a source tree that mirrors the installed package.

The repository installs ``models/``, ``design/`` and ``studies/`` as ``rwsteer.models``,
``rwsteer.design`` and ``rwsteer.studies`` through setuptools ``package-dir``. Griffe,
the static analyser behind mkdocstrings, resolves ``rwsteer`` to ``src/rwsteer`` and
cannot see the three mapped sub-packages there. Before each build this hook writes
``build/api-src/rwsteer/``: symbolic links to every entry of ``src/rwsteer`` plus links
named ``models``, ``design`` and ``studies`` to the top-level folders. ``mkdocs.yml``
points the Python handler at ``build/api-src``, so the sources are analysed statically
(nothing is imported) exactly as they are installed.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
TREE = ROOT / "build" / "api-src"
MAPPED = {"models": "models", "design": "design", "studies": "studies"}
"""Sub-package name -> folder at the repository top (as in ``[tool.setuptools.package-dir]``)."""


def build_tree(root: Path = ROOT, tree: Path = TREE) -> Path:
    """(Re)create the mirrored source tree; return the package folder."""
    package = tree / "rwsteer"
    if tree.exists():
        shutil.rmtree(tree)
    package.mkdir(parents=True)
    for entry in sorted((root / "src" / "rwsteer").iterdir()):
        if entry.name != "__pycache__":
            (package / entry.name).symlink_to(entry)
    for name, folder in MAPPED.items():
        (package / name).symlink_to(root / folder, target_is_directory=True)
    return package


def on_startup(**kwargs: Any) -> None:
    """MkDocs ``on_startup`` event: build the tree before any plugin reads it."""
    build_tree()
