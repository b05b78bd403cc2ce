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

import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from layout import ROOT, build_tree

TREE = ROOT / "build" / "api-src"


def on_startup(**kwargs: Any) -> None:
    """MkDocs ``on_startup`` event: build the tree before any plugin reads it."""
    build_tree(TREE)
