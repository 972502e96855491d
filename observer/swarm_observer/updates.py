"""The operator's map updates as the observer shows them (docs/model.md, "Operator updates").

An update is a versioned layer over the mission's prior: a whole new heatmap, or clue disks whose cells'
weights are multiplied by the clue's weight (Euclidean radius in cells, centre to centre; overlaps multiply),
as `coordinator-free/src/map_layer.rs` computes it. The greatest version wins.
"""

from __future__ import annotations

from typing import Any


def layered(weights: list[float], width: int, height: int, update: dict[str, Any]) -> list[float]:
    """The prior `update` makes of `weights` (a W x H grid, index `y * width + x`)."""
    ((kind, layer),) = update["layer"].items()
    if kind == "Heatmap":
        return [float(w) for w in layer]
    out = list(weights)
    for c in layer:
        cx, cy, r = c["x"], c["y"], c["radius"]
        for y in range(max(cy - r, 0), min(cy + r, height - 1) + 1):
            for x in range(max(cx - r, 0), min(cx + r, width - 1) + 1):
                if (x - cx) ** 2 + (y - cy) ** 2 <= r * r:
                    out[y * width + x] *= c["weight"]
    return out


def fits(update: dict[str, Any], width: int, height: int) -> bool:
    """Whether `update` is a layer of a W x H grid (the drones drop the ones that are not)."""
    ((kind, layer),) = update["layer"].items()
    if update["version"] == 0:
        return False
    if kind == "Heatmap":
        return len(layer) == width * height
    return all(c["x"] < width and c["y"] < height and 0 <= c["weight"] for c in layer)


def describe(update: dict[str, Any]) -> str:
    """One line for the live log: `v5: clues 3,4 r2 x20` or `v5: a new heatmap of 900 cells`."""
    ((kind, layer),) = update["layer"].items()
    if kind == "Heatmap":
        return f"v{update['version']}: a new heatmap of {len(layer)} cells"
    clues = "; ".join(f"{c['x']},{c['y']} r{c['radius']} x{c['weight']:g}" for c in layer)
    return f"v{update['version']}: clues {clues}"
