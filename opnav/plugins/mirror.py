"""The left-right mirror image of a percept and of an action set, for policies that keep the world's symmetry.

Reflecting a world in the robot's heading line turns a beam at angle a into the beam at -a, a
target at bearing b into one at -b (its distance unchanged), and an action that turns by w
(a move along direction d) into the one that turns by -w (along -d). The navigation task is
the same in the mirrored world, so a policy that knows no side better than the other gives
the mirrored action the probability it gives the action: pi(a | s) = pi(m(a) | m(s)).
`actor-critic`'s `mirror` option builds that symmetry into its networks (B. Ravindran and
A. G. Barto, "Symmetries and model minimization in Markov decision processes", 2001; E. van
der Pol et al., "MDP homomorphic networks", NeurIPS 2020): each output is the mean of the
network's output for the percept and its image's for the mirrored one.

`beam_image` and `action_image` give the permutations; they refuse a ring or an action set
that has no mirror image (one beam at 45 degrees and none at -45) in one line naming the option.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from opnav.core.errors import ConfigError
from opnav.plugins.drive import Move

#: how far two angles (rad) or lengths (m) may be apart and still count as each other's image
TOLERANCE = 1e-9


def _image(n: int, same: Callable[[int, int], bool], option: str, needs: str) -> np.ndarray:
    """Each of `n` items paired with its mirror image, the first unpaired item `same(i, j)`
    accepts (itself, where it is its own image): a permutation that is its own inverse, so
    mirroring twice is the identity even where two beams share an angle. A ConfigError naming
    `option` and saying what it `needs` where an item has none."""
    out = np.full(n, -1, dtype=np.int64)
    for i in range(n):
        if out[i] < 0:
            match = next((j for j in range(i, n) if out[j] < 0 and same(i, j)), None)
            if match is None:
                raise ConfigError(f"{option}: the mirror needs {needs}; make them symmetric, or {option} = false")
            out[i], out[match] = match, i
    return out


def _opposite(a: float, b: float) -> bool:
    """Whether angles a and b (rad) are each other's negatives, modulo a full turn."""
    return abs(math.remainder(a + b, math.tau)) <= TOLERANCE


def beam_image(angles: Sequence[float], option: str) -> np.ndarray:
    """`index` with beam `index[i]` at the mirror angle of beam i (radians); a ConfigError naming
    `option` where a beam has no mirror."""
    degrees = ", ".join(f"{math.degrees(a):g}" for a in angles)
    needs = f"a beam at -a for every beam at a, and the sensor's beams are at {degrees} degrees"
    return _image(len(angles), lambda i, j: _opposite(angles[i], angles[j]), option, needs)


def action_image(moves: Sequence[Move], option: str) -> np.ndarray:
    """`index` with action `index[k]` the mirror of action k (its advance, and its direction and
    turn negated); a ConfigError naming `option` where an action has no mirror."""

    def same(i: int, j: int) -> bool:
        a, b = moves[i], moves[j]
        return (
            abs(a.advance - b.advance) <= TOLERANCE
            and _opposite(a.turn, b.turn)
            and (a.advance == 0.0 or _opposite(a.direction, b.direction))
        )

    turns = ", ".join(f"{math.degrees(m.turn):g}" for m in moves)
    needs = f"an action turning by -w for every action turning by w, and the world's turn by {turns} degrees"
    return _image(len(moves), same, option, needs)
