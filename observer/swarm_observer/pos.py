"""Imperfect detection in the observer (docs/model.md section 13): passes per cell, remaining probability, POS.

The drones count a cell's passes as the sum over drones of their grow-only landing counters (the
`Searched` deltas' `count`, and a snapshot's `counts`), plus one on the spawn, and at least one on a cell
known searched only from a digest. The observer merges the same counters the same way (the largest count
heard per drone and cell), so it reads the drones' numbers with no new wire field: a cell keeps
`w * (1 - P)^passes` of its prior and the probability of success is

    POS = sum over cells of w * (1 - (1 - P)^passes) / sum of all w

P itself is not on the wire: it is the mission's `--pod`, given to the observer with its own `--pod` (and
kept in a recording's header). At P = 1 POS is the found share. The spawn is the cell of a round-0 state
(every drone sends one before its first move); an observer that joined later never hears one, and then
counts the spawn's pass only once a drone lands there again.
"""

from __future__ import annotations

from .heatmap import Heatmap


def detected_share(pod: float, passes: int) -> float:
    """The share of a cell's prior its first `passes` passes detect: 1 - (1 - P)^passes."""
    if passes <= 0:
        return 0.0
    if pod >= 1.0:
        return 1.0
    return 1.0 - (1.0 - pod) ** passes


def check_pod(pod: float) -> float:
    """`pod` if it is a probability of detection in (0, 1], else a ValueError saying so."""
    if not (0.0 < pod <= 1.0):
        raise ValueError(f"the probability of detection must lie in (0, 1] (got {pod})")
    return pod


class Passes:
    """Every drone's landing counters merged as the drones merge them, and the POS they add up to."""

    def __init__(self, heatmap: Heatmap, pod: float = 1.0) -> None:
        self.heatmap = heatmap
        # The prior the passes are weighed against: the heatmap, or an operator's update of it.
        self.weights = list(heatmap.weights)
        self.total = heatmap.total
        self.pod = check_pod(pod)
        n = heatmap.width * heatmap.height
        self.counts: dict[int, dict[int, int]] = {}
        self.spawn: int | None = None
        self._searched = bytearray(n)
        self._landings = [0] * n
        self._passes = [0] * n
        self._detected_weight = 0.0

    @property
    def pos(self) -> float:
        """The probability of success of the passes heard, 0..1."""
        return self._detected_weight / self.total if self.total > 0 else 0.0

    def passes(self, cell: int) -> int:
        """The passes over `cell`: landings, plus one on the spawn, at least one once searched."""
        return self._passes[cell]

    def remaining(self) -> list[float]:
        """Every cell's remaining probability: its weight times (1 - P) per pass."""
        return [w * (1.0 - detected_share(self.pod, k)) for w, k in zip(self.weights, self._passes)]

    def reweight(self, weights: list[float]) -> None:
        """Weighs the passes against `weights` from now on (an operator's update replaced the prior, and
        POS is a share of the updated map, docs/model.md section 14)."""
        self.weights = list(weights)
        self.total = sum(self.weights)
        self._detected_weight = sum(w * detected_share(self.pod, k) for w, k in zip(self.weights, self._passes))

    def on_searched(self, cell: int) -> None:
        """`cell` is known searched (a delta, a digest, a reached notice, a drone standing on it)."""
        if not self._searched[cell]:
            self._searched[cell] = 1
            self._update(cell)

    def on_visit(self, drone: int, cell: int, count: int) -> None:
        """Drone `drone`'s landing counter on `cell` is at least `count` (a grow-only counter: the largest
        heard wins, so repeats and reordering change nothing)."""
        mine = self.counts.setdefault(drone, {})
        old = mine.get(cell, 0)
        if count > old:
            mine[cell] = count
            self._landings[cell] += count - old
        self.on_searched(cell)
        self._update(cell)

    def on_spawn(self, cell: int) -> None:
        """The mission's spawn, which counts one pass before any landing."""
        if self.spawn is None:
            self.spawn = cell
            self.on_searched(cell)
            self._update(cell)

    def _update(self, cell: int) -> None:
        passes = self._landings[cell] + (1 if cell == self.spawn else 0)
        if self._searched[cell]:
            passes = max(passes, 1)
        old = self._passes[cell]
        if passes != old:
            w = self.weights[cell]
            self._detected_weight += w * (detected_share(self.pod, passes) - detected_share(self.pod, old))
            self._passes[cell] = passes
