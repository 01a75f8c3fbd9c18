"""Tables of sweep results."""

from __future__ import annotations

from de_distill.eval.sweep import CellResult


def markdown_table(results: list[CellResult]) -> str:
    """One row per object set, one column per pair: ``rate% (successes/episodes)``."""
    sets = list(dict.fromkeys(c.object_set for c in results))
    pairs = list(dict.fromkeys(c.pair for c in results))
    cell = {(c.object_set, c.pair): c for c in results}
    lines = ["| set | " + " | ".join(pairs) + " |", "|---" * (len(pairs) + 1) + "|"]
    for s in sets:
        row = []
        for p in pairs:
            c = cell.get((s, p))
            row.append("" if c is None else f"{c.rate:.0%} ({c.successes}/{c.episodes})")
        lines.append(f"| {s} | " + " | ".join(row) + " |")
    return "\n".join(lines)
