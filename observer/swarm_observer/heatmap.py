"""The mission's heatmap, as the drones load it.

The wire protocol carries neither the grid weights nor a heatmap identity (only the 64-bit mission
fingerprint, which cannot be inverted), so the observer reads the same map file the drones were given:
`--heatmap FILE`, default the bundled `seed-default-30x30.csv` (the drones' default map too).
Weights are min-max rescaled to [0, 10] as `coordinator-free/src/heatmap.rs` does (a flat map is uniformly
10), so found shares match the drones'. Cell index `y * W + x`, y growing north: the file's first line is
the northern edge.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

PACKAGE_DATA = Path(__file__).resolve().parent / "data"
DEFAULT_NAME = "seed-default-30x30.csv"


def default_heatmap() -> Path:
    """The bundled default map: the repo's `assets/heatmaps/` copy, else the one shipped in the package."""
    repo = Path(__file__).resolve().parents[2] / "assets" / "heatmaps" / DEFAULT_NAME
    return repo if repo.is_file() else PACKAGE_DATA / DEFAULT_NAME


@dataclass(frozen=True)
class Heatmap:
    """A W x H grid of weights in [0, 10], indexed `y * width + x` (row 0 = south)."""

    width: int
    height: int
    weights: list[float]
    name: str

    @property
    def total(self) -> float:
        """Sum of all weights (the denominator of the found share)."""
        return sum(self.weights)

    def rows_north_first(self) -> list[list[float]]:
        """The grid as rows, northern edge first (for drawing with the origin at the bottom, reverse)."""
        w = self.width
        return [self.weights[y * w : (y + 1) * w] for y in reversed(range(self.height))]


class HeatmapError(ValueError):
    """A heatmap file that cannot be read; the message names the file and the place."""


def _rescale(values: list[float]) -> list[float]:
    lo, hi = min(values), max(values)
    if hi - lo <= 0:
        return [10.0] * len(values)
    return [(v - lo) / (hi - lo) * 10.0 for v in values]


def _read_csv(path: Path) -> list[list[float]]:
    rows: list[list[float]] = []
    with path.open(newline="") as f:
        for line_no, row in enumerate(csv.reader(f), start=1):
            if not row or all(not c.strip() for c in row):
                continue
            try:
                rows.append([float(c) for c in row])
            except ValueError as e:
                raise HeatmapError(f"{path}: line {line_no}: {e}") from None
    return rows


def _read_npy(path: Path) -> list[list[float]]:
    import numpy as np

    a = np.load(path, allow_pickle=False)
    if a.ndim != 2:
        raise HeatmapError(f"{path}: a heatmap needs 2 dimensions, the array has {a.ndim}")
    return [[float(v) for v in row] for row in a]


def load(path: Path | None = None) -> Heatmap:
    """Loads a `.csv` (one row per line, northern edge first) or `.npy` heatmap."""
    path = Path(path) if path is not None else default_heatmap()
    if not path.is_file():
        raise HeatmapError(f"{path}: no such heatmap file")
    rows = _read_npy(path) if path.suffix.lower() == ".npy" else _read_csv(path)
    if not rows:
        raise HeatmapError(f"{path}: the heatmap is empty")
    width = len(rows[0])
    for i, r in enumerate(rows, start=1):
        if len(r) != width:
            raise HeatmapError(f"{path}: row {i} has {len(r)} values, row 1 has {width}")
    height = len(rows)
    south_first = [v for r in reversed(rows) for v in r]
    return Heatmap(width, height, _rescale(south_first), str(path))
