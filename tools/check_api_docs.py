"""Check that the built API reference documents every public name.

After ``mkdocs build`` (``make docs``), every name in ``__all__`` of
``rwsteer.models``, ``rwsteer.design``, ``rwsteer.studies``, ``rwsteer.testing`` and
``rwsteer.errors`` must have a heading (an HTML ``id``) on its page
``build/site/api/<module>.html``: either
``rwsteer.<module>.<name>`` or, for a name documented from the submodule that defines
it, ``rwsteer.<module>.<submodule>.<name>``. Exit status 1 lists what is missing.
"""

from __future__ import annotations

import importlib
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SITE = ROOT / "build" / "site" / "api"
MODULES = ("models", "design", "studies", "testing", "errors")


def missing_names(site: Path = SITE) -> list[str]:
    """Public names without a heading in the built API pages."""
    missing: list[str] = []
    for short in MODULES:
        module = importlib.import_module(f"rwsteer.{short}")
        html = (site / f"{short}.html").read_text(encoding="utf-8")
        ids = set(re.findall(r'id="([^"]+)"', html))
        prefix = f"rwsteer.{short}."
        for name in module.__all__:
            direct = prefix + name in ids
            nested = any(i.startswith(prefix) and i.endswith("." + name) for i in ids)
            if not (direct or nested):
                missing.append(prefix + name)
    return missing


def main() -> int:
    """Print the missing names; return 1 if there are any."""
    missing = missing_names()
    for name in missing:
        print(f"not in the API reference: {name}", file=sys.stderr)
    if not missing:
        print(f"API reference documents every public name of {len(MODULES)} modules")
    return 1 if missing else 0


if __name__ == "__main__":
    raise SystemExit(main())
