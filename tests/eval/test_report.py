import math

from de_distill.eval.report import rate_grid
from de_distill.eval.sweep import CellResult


def _cell(pair: str, successes: int) -> CellResult:
    return CellResult(policy="p", object_set="cubes", pair=pair, successes=successes,
                      episodes=4, mean_return=0.0, mean_steps=0.0)


def test_rate_grid_puts_pairs_at_top_bottom_and_lifts_on_the_diagonal():
    grid = rate_grid([_cell("red-on-blue", 3), _cell("lift-green", 2), _cell("lift-red", 4),
                      _cell("magenta-on-red", 1), _cell("two-towers", 1)])
    assert grid[0, 2] == 0.75 and grid[1, 1] == 0.5 and grid[0, 0] == 1.0
    # Nothing else is filled: the four-objects prop and programs have no place on the grid.
    assert sum(not math.isnan(v) for v in grid.flat) == 3
