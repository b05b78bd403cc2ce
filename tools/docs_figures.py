"""Regenerate the figures shown in the documentation (``docs/figures/*.png``).

Runs ``rwsteer reproduce fig2|fig4|fig5`` into a temporary folder, then writes each
PNG downscaled and palette-quantised (so the committed figures stay a few hundred kB in
total) to ``docs/figures/``. Run it with ``make docs-figures`` after a change to the
models or the figure code, and commit the PNGs.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
TARGETS = ("fig2", "fig4", "fig5")
MAX_WIDTH = 800
"""Largest width of a committed figure [px] (the site's content column is narrower)."""


def shrink(src: Path, dst: Path, max_width: int = MAX_WIDTH) -> None:
    """Write ``src`` to ``dst`` at most ``max_width`` pixels wide, with 256 colours."""
    with Image.open(src) as im:
        rgb = im.convert("RGB")
        if rgb.width > max_width:
            height = round(rgb.height * max_width / rgb.width)
            rgb = rgb.resize((max_width, height), Image.Resampling.LANCZOS)
        rgb.quantize(colors=256).save(dst, format="PNG", optimize=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Regenerate the figures; return the process exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    parser.add_argument("--rwsteer", default=str(Path(sys.executable).with_name("rwsteer")))
    args = parser.parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="rwsteer-docs-figures-") as tmp:
        for target in TARGETS:
            folder = Path(tmp) / target
            subprocess.run(
                [args.rwsteer, "reproduce", target, "--out", str(folder), "--force"],
                check=True,
                stdout=subprocess.DEVNULL,
            )
            for png in sorted(folder.glob("*.png")):
                shrink(png, out / png.name)
                print(f"{out / png.name}: {(out / png.name).stat().st_size / 1024:.0f} kB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
