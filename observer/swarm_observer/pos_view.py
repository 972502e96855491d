"""Drawing imperfect detection (docs/model.md section 13): the remaining-probability map and POS by round.

Below P = 1 a searched cell is not cleared: it keeps w * (1 - P)^passes of its prior. The map then shows that
remaining probability on the heatmap's colour scale (a cell fades with each pass) instead of greying searched
cells out, and the progress plot shows POS, the drones' own measure of progress (their `--target` counts it),
beside the found share (the weight of the cells searched at least once). At P = 1 both are the same number
and the picture is the one of `render.py`.
"""

from __future__ import annotations

from typing import Any

from .state import MissionState

POS_TITLE = "POS and found share by round"
REMAINING_LABEL = "remaining probability: weight x (1 - P)^passes (0-10)"


def shows_detection(st: MissionState) -> bool:
    """Whether the picture draws imperfect detection (P below 1)."""
    return st.pod < 1.0


def map_values(st: MissionState) -> tuple[list[float], str]:
    """What the map's colour layer shows and its colour-bar label: the weights at P = 1, else every cell's
    remaining probability."""
    if not shows_detection(st):
        return st.prior(), "cell weight (map rescaled to 0-10)"
    return st.passes.remaining(), REMAINING_LABEL


def pos_curve(st: MissionState) -> list[tuple[int, float]]:
    """POS by round as the observer heard it: (round, POS) at every change, then held to the current round."""
    pts = list(st.pos_rounds)
    if pts:
        pts.append((max(st.round, pts[-1][0]), pts[-1][1]))
    return pts


def draw_pos(ax: Any, st: MissionState, max_round: int | None) -> None:
    """The progress plot below P = 1: POS (what the target counts) and the found share, by round."""
    found = list(st.found_rounds)
    if found:
        found.append((max(st.round, found[-1][0]), found[-1][1]))
        ax.step([r for r, _ in found], [f * 100 for _, f in found], where="post", color="tab:blue", alpha=0.5,
                lw=1, label="found (searched once)")
    pts = pos_curve(st)
    if pts:
        ax.step([r for r, _ in pts], [p * 100 for _, p in pts], where="post", color="tab:green", lw=1.8,
                label=f"POS (POD {st.pod:g})")
    finish_progress_axes(ax, st, max_round, "% of the map's weight", POS_TITLE)


def finish_progress_axes(ax: Any, st: MissionState, max_round: int | None, ylabel: str, title: str) -> None:
    """What every progress plot shares: the target line, the round axis, 0-100 %, labels and legend."""
    ax.axhline(st.target * 100, color="tab:red", ls="--", lw=1, label=f"target {st.target * 100:.0f}%")
    last = max(max_round or 0, st.round, 10)
    ax.set_xlim(0, last * 1.05)
    ax.set_ylim(0, 100)
    ax.set_xlabel("round (highest any drone reported)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)


def title_suffix(st: MissionState) -> str:
    """The title's POS part below P = 1 ("" at P = 1)."""
    return f", POS {st.pos * 100:.1f}% (POD {st.pod:g})" if shows_detection(st) else ""
