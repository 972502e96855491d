"""Drawing a mission with matplotlib: heatmap, searched cells, drones and trails, targets, found share by round.

POIs in the claims sense (docs/protocol.md): every unsearched cell of positive weight is a free target (the
coloured heatmap cells); claimed ones are outlined in the holder's colour. Drones claim the cell they step
on next every round, so a star marks only a trip: a target claimed in an earlier round than it was reached.
Layers, bottom to top: heatmap, searched cells (hatched grey), trails, claims, stars, drones. A geo-referenced
mission's axes read longitude and latitude, with their graticule (`geo_axes.py`).
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

from .geo_axes import label_axes
from .outputs import write_atomic
from .pos_view import draw_pos, finish_progress_axes, map_values, shows_detection, title_suffix
from .state import MissionState

HEAT_CMAP = "YlOrRd"  # no greys in it, so the grey of searched cells stands out on every weight
SEARCHED_RGBA = (0.45, 0.45, 0.45, 0.6)


def _colour(i: int) -> Any:
    import matplotlib

    return matplotlib.colormaps["tab10"](i % 10)


def new_figure() -> Any:
    """A figure of the layout `draw` fills."""
    import matplotlib.pyplot as plt

    return plt.figure(figsize=(12, 7))


def title_of(st: MissionState) -> str:
    """The map file, the mission fingerprint, the round and the found share."""
    mission = f"{st.mission:016x}" if st.mission is not None else "(none heard yet)"
    return (
        f"map {Path(st.heatmap.name).name}, mission {mission}: "
        f"round {st.round}, found {st.found * 100:.1f}%{title_suffix(st)} (target {st.target * 100:.0f}%)"
    )


def draw(fig: Any, st: MissionState, note: str = "", max_round: int | None = None) -> None:
    """Redraws the whole figure from the state (cheap enough at a few frames a second for 30x30 grids).

    `note` is a second title line (e.g. "mission over"); `max_round` fixes the found plot's round axis (an
    animation passes the recording's last round so the axis does not rescale from frame to frame)."""
    fig.clear()
    gs = fig.add_gridspec(2, 2, width_ratios=[1.5, 1], height_ratios=[1, 1])
    ax = fig.add_subplot(gs[:, 0])
    _draw_map(fig, ax, st)
    fig.suptitle(title_of(st), fontsize=11)
    if note:
        ax.set_title(note, fontsize=10, color="tab:red" if "over" in note or "stopped" in note else "black")
    if shows_detection(st):
        draw_pos(fig.add_subplot(gs[0, 1]), st, max_round)
    else:
        _draw_found(fig.add_subplot(gs[0, 1]), st, max_round)
    _draw_table(fig.add_subplot(gs[1, 1]), st)
    fig.tight_layout()


def _draw_map(fig: Any, ax: Any, st: MissionState) -> None:
    import numpy as np
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Rectangle

    hm = st.heatmap
    w, h = hm.width, hm.height
    # The drones plan on the prior through the operator's update (and below P = 1 on what is left of it).
    values, label = map_values(st)
    weights = np.array(values, dtype=float).reshape(h, w)
    im = ax.imshow(weights, origin="lower", cmap=HEAT_CMAP, vmin=0, vmax=10, interpolation="nearest", zorder=0)
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02, label=label)
    # Below P = 1 a searched cell keeps remaining probability: hatch it without hiding its colour.
    face, edge = ((0, 0, 0, 0), SEARCHED_RGBA) if shows_detection(st) else (SEARCHED_RGBA, "white")
    cells = [c for c, s in enumerate(st.searched) if s]
    boxes = [[(c % w - 0.5, c // w - 0.5), (c % w + 0.5, c // w - 0.5), (c % w + 0.5, c // w + 0.5),
              (c % w - 0.5, c // w + 0.5)] for c in cells]
    ax.add_collection(
        PolyCollection(boxes, facecolors=[face], edgecolors=[edge], linewidths=0, hatch="////", zorder=1)
    )
    for d in st.drones.values():
        if len(d.trail) > 1:
            xs, ys = zip(*d.trail)
            ax.plot(xs, ys, color=_colour(d.id), lw=1.4, alpha=0.9, zorder=2)
    for holder, cell in st.claims.items():
        ax.add_patch(Rectangle((cell % w - 0.5, cell // w - 0.5), 1, 1, fill=False, ec=_colour(holder), lw=2,
                               zorder=3))
        d = st.drones.get(holder)
        if d is not None and d.x is not None:
            ax.plot([d.x, cell % w], [d.y, cell // w], color=_colour(holder), lw=0.8, ls=":", zorder=3)
    for cell, who in st.trips.items():
        ax.plot(cell % w, cell // w, marker="*", ms=10, color=_colour(who), mec="black", mew=0.6, ls="",
                zorder=4)
    for d in st.drones.values():
        if d.x is None:
            continue
        marker = "o" if d.alive else ("s" if d.done else "X")
        ax.plot(d.x, d.y, marker=marker, ms=14 if marker == "X" else 12, color=_colour(d.id), mec="black",
                mew=0.8, ls="", zorder=5)
        ax.annotate(str(d.id), (d.x, d.y), color="white", fontsize=7, fontweight="bold", ha="center",
                    va="center", zorder=6)
    _draw_update(ax, st)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(-0.5, h - 0.5)
    if st.georef is not None:
        label_axes(ax, st.georef)
    else:
        ax.set_xlabel("x (cells, east)")
        ax.set_ylabel("y (cells, north)")


def _draw_update(ax: Any, st: MissionState) -> None:
    """The operator's update: its clue disks as dashed circles, and its version in a corner."""
    from matplotlib.patches import Circle

    if st.update is None:
        return
    ((kind, layer),) = st.update["layer"].items()
    if kind == "Clues":
        for c in layer:
            ax.add_patch(Circle((c["x"], c["y"]), c["radius"] + 0.5, fill=False, ec="tab:blue", lw=1.6, ls="--",
                                zorder=4))
    ax.text(0.01, 0.99, f"operator update v{st.update['version']}", transform=ax.transAxes, ha="left", va="top",
            fontsize=8, color="tab:blue", zorder=7)


def _legend_handles() -> list[Any]:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    grey, edge = "0.6", "black"

    def marker(m: str, label: str, ms: float = 9) -> Any:
        return Line2D([], [], marker=m, ls="", ms=ms, color=grey, mec=edge, label=label)

    return [
        Patch(facecolor=SEARCHED_RGBA, edgecolor="white", hatch="////", label="searched cell"),
        Line2D([], [], color=grey, lw=1.4, label="trail"),
        Patch(fill=False, edgecolor=grey, lw=2, label="claimed target (holder's colour)"),
        marker("*", "target reached after a trip", 11),
        marker("o", "drone flying (number = id)"),
        marker("s", "drone done (mission over)"),
        marker("X", "drone gone before done"),
    ]


def _draw_found(ax: Any, st: MissionState, max_round: int | None) -> None:
    pts = list(st.found_rounds)
    if pts:
        pts.append((max(st.round, pts[-1][0]), pts[-1][1]))  # the line reaches the current round
        ax.step([r for r, _ in pts], [f * 100 for _, f in pts], where="post", color="tab:blue", label="found")
    finish_progress_axes(ax, st, max_round, "found (% of the map's weight)", "found share by round")


def _draw_table(ax: Any, st: MissionState) -> None:
    ax.axis("off")
    w = st.heatmap.width
    lines = ["drone  alive  mode        round  battery  target x,y"]
    for i in sorted(st.drones):
        d = st.drones[i]
        tgt = "-" if d.target is None else f"{d.target % w},{d.target // w}"
        bat = "-" if d.battery is None else str(d.battery)
        lines.append(f"{i:5d}  {'yes' if d.alive else 'no':5s}  {d.mode:10s}  {d.round:5d}  {bat:>7s}  {tgt}")
    lines.append("")
    lines.append(f"messages {st.messages}, snapshots {st.snapshots}")
    lines.extend(textwrap.wrap(st.dropped_summary(), 56, subsequent_indent="  "))
    ids = sorted(st.drones)
    for j, line in enumerate(lines[:24]):
        colour = _colour(ids[j - 1]) if 0 < j <= len(ids) else "black"
        ax.text(0, 1 - j * 0.07, line, family="monospace", fontsize=8, va="top", color=colour)
    ax.legend(handles=_legend_handles(), loc="lower left", ncol=2, fontsize=8, title="map legend",
              title_fontsize=8, borderaxespad=0)


def save_png(st: MissionState, path: Path, note: str = "") -> Path:
    """Writes the picture of the state to `path` atomically (Agg, no display needed); returns where it went."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig = new_figure()
    try:
        draw(fig, st, note)
        return write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=100))
    finally:
        plt.close(fig)
