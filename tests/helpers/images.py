"""What a written figure must hold: a PNG of its figure's size in pixels with a plot on it."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image

#: The eight bytes every PNG file starts with.
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

#: A pixel whose channels differ by more than this is coloured (data), not gray (axes, text).
_CHROMA = 60


def figure_pixels(fig, dpi: float) -> tuple[int, int]:
    """(width, height) in pixels of a Matplotlib figure saved at ``dpi``."""
    width, height = fig.get_size_inches()
    return round(width * dpi), round(height * dpi)


def assert_png_drawn(path: str | Path, size: tuple[int, int] | None = None, *,
                     min_ink: float = 0.02, min_color: int = 20) -> np.ndarray:
    """Check that ``path`` is a PNG of ``size`` pixels with something plotted on it.

    At least ``min_ink`` of its pixels differ from the background (the corner pixel), and
    at least ``min_color`` pixels are coloured: empty axes with their labels and title are
    gray only (about 3 % ink and no coloured pixel at 110 dpi), while the data is drawn in
    colour (the track of one vehicle at 40 dpi has about 30 coloured pixels, a formation's
    panels at 110 dpi thousands). Returns the RGB pixels.
    """
    path = Path(path)
    data = path.read_bytes()
    assert data.startswith(PNG_SIGNATURE), f"{path.name} is not a PNG"
    with Image.open(io.BytesIO(data)) as image:
        assert image.format == "PNG", path.name
        if size is not None:
            assert image.size == tuple(size), f"{path.name}: {image.size} pixels, not {size}"
        rgb = np.asarray(image.convert("RGB"), dtype=np.int16)
    ink = float(np.any(rgb != rgb[0, 0], axis=-1).mean())
    color = int(np.count_nonzero(rgb.max(axis=-1) - rgb.min(axis=-1) > _CHROMA))
    assert ink >= min_ink, f"{path.name} is blank: {ink:.2%} of its pixels drawn"
    assert color >= min_color, f"{path.name} has no coloured plot: {color} coloured pixels"
    return rgb
