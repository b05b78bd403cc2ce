"""Regenerate the figures shown in the documentation (``docs/figures/*.png``).

Runs ``rwsteer reproduce fig2|fig4|fig5`` into a temporary folder and draws the
sign-convention figure (``rwsteer.studies.conventions_figure``), then writes each PNG
downscaled and palette-quantised (so the committed figures stay a few hundred kB in
total) to ``docs/figures/``, keeping the ``rwsteer`` PNG text chunks (the
sign-convention figure carries the fingerprint its test compares). Run it with
``make docs-figures`` after a change to the models or the figure code, and commit the
PNGs.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from PIL import Image, PngImagePlugin

from rwsteer.studies.conventions_figure import write_conventions_figure

ROOT = Path(__file__).resolve().parent.parent
REPRODUCED = ("fig2", "fig4", "fig5")
"""Figures written by ``rwsteer reproduce TARGET``."""
CONVENTIONS = "conventions"
"""The sign-convention figure, ``docs/figures/conventions.png``."""
TARGETS = (*REPRODUCED, CONVENTIONS)
MAX_WIDTH = 800
"""Largest width of a committed figure [px] (the site's content column is narrower)."""


def shrink(src: Path, dst: Path, max_width: int = MAX_WIDTH) -> None:
    """Write ``src`` to ``dst`` at most ``max_width`` pixels wide, with 256 colours.

    The text chunks of ``src`` whose key starts with ``rwsteer`` are copied to ``dst``
    (other chunks, such as matplotlib's version, are dropped).
    """
    with Image.open(src) as im:
        chunks = {k: v for k, v in getattr(im, "text", {}).items() if k.startswith("rwsteer")}
        rgb = im.convert("RGB")
        if rgb.width > max_width:
            height = round(rgb.height * max_width / rgb.width)
            rgb = rgb.resize((max_width, height), Image.Resampling.LANCZOS)
        info = PngImagePlugin.PngInfo()
        for key, value in chunks.items():
            info.add_text(key, value)
        rgb.quantize(colors=256).save(dst, format="PNG", optimize=True, pnginfo=info)


def main(argv: Sequence[str] | None = None) -> int:
    """Regenerate the figures; return the process exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    parser.add_argument("--rwsteer", default=str(Path(sys.executable).with_name("rwsteer")))
    parser.add_argument(
        "--only",
        choices=TARGETS,
        action="append",
        help="regenerate only this figure (repeatable; default: all)",
    )
    args = parser.parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    targets = args.only or TARGETS
    with tempfile.TemporaryDirectory(prefix="rwsteer-docs-figures-") as tmp:
        for target in targets:
            folder = Path(tmp) / target
            if target == CONVENTIONS:
                folder.mkdir()
                write_conventions_figure(folder / "conventions.png")
            else:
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
