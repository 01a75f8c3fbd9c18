"""Reports of sweep results: markdown tables, CSV/JSON, heatmaps and a comparison plot."""

from __future__ import annotations

import csv
import json
import textwrap
from pathlib import Path

import numpy as np

from de_distill.eval.sweep import CellResult
from de_distill.sim.objects import COLOURS


def pooled_rate(cells: list[CellResult]) -> float:
    """Successes over episodes of several cells (0 for none): every episode weighs the same."""
    episodes = sum(c.episodes for c in cells)
    return sum(c.successes for c in cells) / episodes if episodes else 0.0


def markdown_table(results: list[CellResult]) -> str:
    """One row per (policy, set), one column per pair: ``rate% (successes/episodes)``."""
    pairs = list(dict.fromkeys(c.pair for c in results))
    rows = list(dict.fromkeys((c.policy, c.object_set) for c in results))
    cell = {(c.policy, c.object_set, c.pair): c for c in results}
    multi = len({p for p, _ in rows}) > 1
    head = ["policy", "set"] if multi else ["set"]
    lines = ["| " + " | ".join(head + pairs) + " |", "|---" * (len(head) + len(pairs)) + "|"]
    for policy, object_set in rows:
        values = []
        for pair in pairs:
            c = cell.get((policy, object_set, pair))
            values.append("" if c is None else f"{c.rate:.0%} ({c.successes}/{c.episodes})")
        label = [policy, object_set] if multi else [object_set]
        lines.append("| " + " | ".join(label + values) + " |")
    return "\n".join(lines)


def write_results(out: Path, results: list[CellResult]) -> None:
    """``results.json`` and ``results.csv`` (each written aside, then renamed)."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [c.to_dict() for c in results]
    tmp = out / "results.json.partial"
    tmp.write_text(json.dumps(rows, indent=1))
    tmp.replace(out / "results.json")
    tmp = out / "results.csv.partial"
    with open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    tmp.replace(out / "results.csv")
    (out / "table.md").write_text(markdown_table(results) + "\n")


def slug(policy: str) -> str:
    """A policy spec as a file-name part (used for heatmaps and videos)."""
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in policy)[-60:]


def rate_grid(cells: list[CellResult]) -> np.ndarray:
    """Success rates as a top x bottom colour grid (NaN: not run), ``lift-X`` at (X, X)."""
    grid = np.full((len(COLOURS), len(COLOURS)), np.nan)
    for c in cells:
        top, _, bottom = c.pair.removeprefix("lift-").partition("-on-")
        if {top, bottom or top} <= set(COLOURS):  # not the four-objects prop
            grid[COLOURS.index(top), COLOURS.index(bottom or top)] = c.rate
    return grid


def heatmaps(out: Path, results: list[CellResult]) -> list[Path]:
    """Per policy, top colour x bottom colour success, one panel per set; lifts (``lift-X``)
    on the diagonal, which no pair occupies."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for policy in dict.fromkeys(c.policy for c in results):
        mine = [c for c in results if c.policy == policy
                and ("-on-" in c.pair or c.pair.startswith("lift-"))]
        sets = list(dict.fromkeys(c.object_set for c in mine))
        if not sets:
            continue
        top_label = "top (diagonal: lift)" if any(c.pair.startswith("lift-") for c in mine) \
            else "top"
        fig, axes = plt.subplots(1, len(sets), figsize=(2.6 * len(sets), 2.8), squeeze=False)
        for ax, object_set in zip(axes[0], sets, strict=True):
            grid = rate_grid([c for c in mine if c.object_set == object_set])
            ax.imshow(grid, vmin=0, vmax=1, cmap="viridis")
            for (i, j), v in np.ndenumerate(grid):
                if not np.isnan(v):
                    ax.text(j, i, f"{v:.0%}", ha="center", va="center",
                            color="white" if v < 0.6 else "black", fontsize=8)
            ax.set_xticks(range(3), COLOURS, fontsize=7)
            ax.set_yticks(range(3), COLOURS, fontsize=7)
            ax.set_title(object_set, fontsize=9)
            ax.set_xlabel("bottom", fontsize=7)
            ax.set_ylabel(top_label, fontsize=7)
        # the full policy name, wrapped to the figure's width (checkpoint:PATH can be long)
        fig.suptitle(textwrap.fill(policy, max(24, int(12 * fig.get_figwidth()))), fontsize=9)
        fig.tight_layout()
        path = out / f"heatmap_{slug(policy)}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths


def comparison_plot(out: Path, results: list[CellResult]) -> Path:
    """Mean success per set for each policy, side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    policies = list(dict.fromkeys(c.policy for c in results))
    sets = list(dict.fromkeys(c.object_set for c in results))
    # The legend goes below the axes, one full policy name a row, so neither the bars nor
    # long names (checkpoint:PATH) are covered or cut, for any number of policies and sets.
    fig, ax = plt.subplots(figsize=(max(4.0, 1.5 + 1.1 * len(sets)), 3.2 + 0.25 * len(policies)))
    width = 0.8 / len(policies)
    for k, policy in enumerate(policies):
        cells = [[c.rate for c in results if c.policy == policy and c.object_set == s]
                 for s in sets]
        means = [np.mean(rates) if rates else np.nan for rates in cells]  # no bar: not run
        ax.bar(np.arange(len(sets)) + k * width, means, width, label=policy)
    ax.set_xticks(np.arange(len(sets)) + 0.4 - width / 2, sets)
    ax.set_ylim(0, 1)
    ax.set_ylabel("success\n(mean over pairs)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.12), ncols=1,
              frameon=False)
    path = out / "comparison.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
