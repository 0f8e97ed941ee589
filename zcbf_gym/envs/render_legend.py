"""The legend band under a rendered picture: which colour is which thing.

The band has a fixed height for a given picture width (room for the scene's own entries
plus :data:`MAX_EXTRA_ENTRIES` from overlays), so every frame of an episode, and of a GIF,
has the same size whatever the overlays add. Entries are laid out in cells of
:data:`CELL_WIDTH` pixels, row by row; entries beyond the band's room are left out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from zcbf_gym.common.validation import check_choice, check_fields, check_ints, check_str

Color = tuple[int, int, int]

LEGEND_KINDS = ("patch", "ring", "line", "dot")
CELL_WIDTH = 124
"""Width of one legend cell [px]: a 12 px swatch and ~16 characters at 14 px."""
LINE_HEIGHT = 18
"""Height of one legend row [px]."""
MAX_EXTRA_ENTRIES = 6
"""Entries the band keeps room for beyond the scene's own (the safety filter adds 5)."""
BAND_COLOR: Color = (236, 236, 236)
LABEL_COLOR: Color = (20, 20, 20)


@dataclass(frozen=True)
class LegendEntry:
    """A legend entry: a swatch of ``kind`` (``"patch"``, ``"ring"``, ``"line"`` or
    ``"dot"``) in RGB ``color`` and its ``label``.

    Passed among the items of ``env.unwrapped.set_render_overlay``, it is drawn in the
    legend band under the picture, not in the world: code that draws overlays says
    what its colours mean.
    """

    label: str
    color: Color
    kind: str = "patch"

    def __post_init__(self) -> None:
        check_str("LegendEntry", "label", self.label, empty=False)
        check_fields(self, check_ints, {"color": {"size": 3, "low": 0, "high": 255}})
        check_choice("LegendEntry", "kind", self.kind, LEGEND_KINDS)


def per_row(width: int) -> int:
    """Legend cells per row of a picture ``width`` [px] wide (at least one)."""
    return max(1, width // CELL_WIDTH)


def band_height(width: int, scene_entries: int) -> int:
    """Height [px] of the band for ``scene_entries`` plus :data:`MAX_EXTRA_ENTRIES`."""
    rows = math.ceil((scene_entries + MAX_EXTRA_ENTRIES) / per_row(width))
    return rows * LINE_HEIGHT + 6


def draw_band(
    pygame: Any, surface: Any, top: int, entries: Sequence[LegendEntry], font: Any
) -> None:
    """Fill the band from pixel row ``top`` down and draw ``entries`` (duplicates once)."""
    width, height = surface.get_size()
    pygame.draw.rect(surface, BAND_COLOR, (0, top, width, height - top))
    unique = list(dict.fromkeys(entries))
    columns = per_row(width)
    rows = max(0, (height - top - 6) // LINE_HEIGHT)
    for index, entry in enumerate(unique[: rows * columns]):
        x = 6 + (index % columns) * CELL_WIDTH
        y = top + 4 + (index // columns) * LINE_HEIGHT
        _swatch(pygame, surface, entry, x, y)
        surface.blit(font.render(entry.label, True, LABEL_COLOR), (x + 17, y + 1))


def _swatch(pygame: Any, surface: Any, entry: LegendEntry, x: int, y: int) -> None:
    draw, color = pygame.draw, entry.color
    if entry.kind == "patch":
        draw.rect(surface, color, (x, y, 12, 12))
    elif entry.kind == "ring":
        draw.circle(surface, color, (x + 6, y + 6), 6, 2)
    elif entry.kind == "line":
        draw.line(surface, color, (x, y + 6), (x + 12, y + 6), 3)
    else:  # a LiDAR-hit-sized dot
        draw.rect(surface, color, (x + 4, y + 4, 4, 4))
