"""Drawing a mission with matplotlib: heatmap, searched cells, drones and trails, POIs, found % over time.

POIs in the claims sense (docs/protocol.md): every unsearched cell of positive weight is a free target (the
bright heatmap cells); claimed ones are outlined in the holder's colour; reached ones carry a star.
"""

from __future__ import annotations

from typing import Any

from .state import MissionState


def _colour(i: int) -> Any:
    import matplotlib

    return matplotlib.colormaps["tab10"](i % 10)


def new_figure() -> Any:
    """A figure of the layout `draw` fills."""
    import matplotlib.pyplot as plt

    return plt.figure(figsize=(11, 6.5))


def draw(fig: Any, st: MissionState, title: str = "") -> None:
    """Redraws the whole figure from the state (cheap enough at a few frames a second for 30x30 grids)."""
    import numpy as np
    from matplotlib.patches import Rectangle

    fig.clear()
    gs = fig.add_gridspec(2, 2, width_ratios=[1.6, 1], height_ratios=[1, 1])
    ax = fig.add_subplot(gs[:, 0])
    ax_found = fig.add_subplot(gs[0, 1])
    ax_list = fig.add_subplot(gs[1, 1])
    hm = st.heatmap
    w, h = hm.width, hm.height
    weights = np.array(hm.weights, dtype=float).reshape(h, w)
    ax.imshow(weights, origin="lower", cmap="magma", vmin=0, vmax=10, interpolation="nearest")
    searched = np.array(st.searched, dtype=float).reshape(h, w)
    overlay = np.zeros((h, w, 4))
    overlay[..., :3] = 0.55
    overlay[..., 3] = searched * 0.65
    ax.imshow(overlay, origin="lower", interpolation="nearest")
    for cell, who in st.reached.items():
        ax.plot(cell % w, cell // w, marker="*", ms=5, color=_colour(who), ls="", alpha=0.9)
    for holder, cell in st.claims.items():
        ax.add_patch(Rectangle((cell % w - 0.5, cell // w - 0.5), 1, 1, fill=False, ec=_colour(holder), lw=2))
        d = st.drones.get(holder)
        if d is not None and d.x is not None:
            ax.plot([d.x, cell % w], [d.y, cell // w], color=_colour(holder), lw=0.8, ls=":")
    for d in st.drones.values():
        if d.x is None:
            continue
        if len(d.trail) > 1:
            xs, ys = zip(*d.trail)
            ax.plot(xs, ys, color=_colour(d.id), lw=1.2, alpha=0.8)
        ax.plot(
            d.x, d.y, marker="o" if d.alive else "X", ms=11, color=_colour(d.id), mec="white", ls="", zorder=5
        )
        ax.annotate(str(d.id), (d.x, d.y), color="white", fontsize=7, ha="center", va="center", zorder=6)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(-0.5, h - 0.5)
    ax.set_title(
        title or f"round {st.round}, found {st.found * 100:.1f}% (grey: searched, box: claimed by, star: reached by)",
        fontsize=9,
    )
    ts = st.found_history
    if ts:
        t0 = st.start if st.start is not None else ts[0][0]
        ax_found.step([t - t0 for t, _ in ts], [f * 100 for _, f in ts], where="post")
    ax_found.set_ylim(0, 100)
    ax_found.set_xlabel("seconds")
    ax_found.set_ylabel("found %")
    ax_found.grid(alpha=0.3)
    ax_list.axis("off")
    lines = ["drone  alive  mode        round  battery  target"]
    for i in sorted(st.drones):
        d = st.drones[i]
        tgt = "-" if d.target is None else f"{d.target % w},{d.target // w}"
        bat = "-" if d.battery is None else str(d.battery)
        lines.append(f"{i:5d}  {'yes' if d.alive else 'no':5s}  {d.mode:10s}  {d.round:5d}  {bat:>7s}  {tgt}")
    dropped = sum(st.dropped.values())
    lines.append("")
    lines.append(f"messages {st.messages}, snapshots {st.snapshots}, dropped {dropped} {dict(st.dropped)}")
    ids = sorted(st.drones)
    for j, line in enumerate(lines[:24]):
        colour = _colour(ids[j - 1]) if 0 < j <= len(ids) else "black"
        ax_list.text(0, 1 - j * 0.07, line, family="monospace", fontsize=8, va="top", color=colour)
    fig.tight_layout()


def save_png(st: MissionState, path: str, title: str = "") -> None:
    """Writes the picture of the state to `path` (Agg, no display needed)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig = new_figure()
    draw(fig, st, title)
    fig.savefig(path, dpi=100)
    plt.close(fig)
