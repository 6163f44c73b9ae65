"""A plot of the scheduled curves: each active morph's weight over time, with
the score's blocks drawn under it (like the seed's Figure 1.5).

Curves that coincide (morphs one rule moves together) stay visible: each morph has its
own colour and dash pattern, and the legend sits beside the plot, not on it. Block labels
stay inside the figure: a label runs to the right of its bar, or ends at the right edge."""
from __future__ import annotations

import io

import numpy as np

DASHES = ("-", (0, (5, 2)), (0, (2, 1.5)), (0, (6, 2, 1.5, 2)), (0, (1, 1.5)), (0, (8, 2, 1.5, 2, 1.5, 2)))


def plot_figure(result, title: str = ""):
    """The figure, for plot_png and for tests that look at what it draws."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    timeline, score = result.timeline, result.score
    duration = max(score.duration, 1e-3)
    t = np.linspace(0.0, duration, max(200, int(duration * 200)))
    blocks = list(score.blocks)
    curves = list(timeline.curves.items())
    columns = 1 if len(curves) <= 18 else 2
    turns = getattr(timeline, "joints", {})       # head, neck and eye angles, under the morphs
    ratios = [3] + ([2] if turns else []) + [max(1, 0.35 * len(blocks))]
    fig, axes = plt.subplots(len(ratios), 1, figsize=(10 + 1.3 * columns, 3.2 + 0.28 * max(len(blocks), 4)
                                                      + 2.0 * bool(turns)), sharex=True,
                             gridspec_kw={"height_ratios": ratios}, layout="constrained")
    ax, lanes = axes[0], axes[-1]
    cmap = plt.get_cmap("tab20")
    for i, (morph, curve) in enumerate(curves):
        ax.plot(t, curve.value(t), label=morph, color=cmap(i % 20), linestyle=DASHES[(i // 20 + i) % len(DASHES)],
                linewidth=1.8 - 0.25 * (i % 3))
    ax.set_ylabel("weight")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.set_title(title or result.module.file)
    if curves:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), ncol=columns, fontsize=7, frameon=False,
                  borderaxespad=0.0, handlelength=3.0)
    if turns:
        angles = axes[1]
        for i, (channel, curve) in enumerate(turns.items()):
            angles.plot(t, curve.value(t), label=channel, color=cmap(i % 20), linewidth=1.6)
        angles.set_ylabel("degrees")
        angles.axhline(0.0, color="#888888", linewidth=0.6)
        angles.grid(alpha=0.3)
        angles.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False, borderaxespad=0.0)
    labels = []
    for row, block in enumerate(blocks):
        colour = "#c0504d" if block.kind == "face" else "#4f81bd"
        bar = lanes.barh(row, block.end - block.start, left=block.start, height=0.7, color=colour, alpha=0.8)[0]
        labels.append((lanes.text(block.start, row, f" {block.label}  ({block.rule}) ", va="center", ha="left",
                                  fontsize=7, clip_on=False), bar, block))
    lanes.set_yticks([])
    lanes.set_ylim(len(blocks) - 0.4, -0.6)
    lanes.set_xlabel("time (s)")
    lanes.set_xlim(0, duration)
    _place_labels(fig, labels, duration)
    return fig


def _place_labels(fig, labels, duration: float) -> None:
    """Each block's label inside its bar (white) if it fits, else after it (black), and, if
    that would leave the figure, ending at the bar's end or at the figure's right edge."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    right = fig.bbox.x1
    for text, bar, block in labels:
        box, room = text.get_window_extent(renderer), bar.get_window_extent(renderer)
        if box.x1 <= room.x1:
            text.set_color("white")
            continue
        text.set_color("black")
        if box.x1 > right:
            text.set_horizontalalignment("right")
            text.set_x(min(block.end, duration) if room.x1 - box.width >= fig.bbox.x0 else duration)


def plot_png(result, title: str = "", dpi: int = 110) -> bytes:
    import matplotlib.pyplot as plt

    fig = plot_figure(result, title)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, metadata={"Software": None})
    plt.close(fig)
    return buffer.getvalue()
