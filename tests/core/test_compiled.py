"""The compiled kernels' building blocks: bit-for-bit twins of `math`, and switching numba off."""

from __future__ import annotations

import math

import numpy as np
import pytest

from opnav.core import compiled
from opnav.core.batched import exact

rng = np.random.default_rng(0)
X = np.concatenate([rng.uniform(-40, 40, 20_000), rng.normal(0, 1e-6, 2_000), np.arange(-30, 31) * math.pi / 2])
Y = rng.uniform(-40, 40, X.size)
HALVES = np.arange(-60, 61) * (math.tau / 2)  # remainder's half-way cases, both signs of zero


def _bits(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, dtype=float).view(np.int64)


@pytest.mark.parametrize(
    ("fn", "args"),
    [
        (math.cos, (X,)),
        (math.sin, (X,)),
        (math.exp, (X / 4,)),
        (math.atan2, (Y, X)),
        (pow, (np.abs(X) + 1.0, -0.5)),
        (math.degrees, (X,)),
        (math.remainder, (X * 9, math.tau)),
        (math.remainder, (HALVES, math.tau)),
    ],
)
def test_exact_gives_the_math_functions_numbers_bit_for_bit(fn, args):
    scalars = [a.tolist() if isinstance(a, np.ndarray) else [a] * X.size for a in args]
    want = [fn(*row) for row in zip(*scalars)]
    np.testing.assert_array_equal(_bits(exact(fn, *args)), _bits(want))


def test_exact_raises_where_the_math_function_raises():
    with pytest.raises(ValueError):
        exact(math.remainder, np.array([1.0, math.inf]), math.tau)
    with pytest.raises(OverflowError):
        exact(math.exp, np.array([0.0, 1000.0]))


def test_remainder_is_cpythons_as_plain_python_too():
    for x in [*X[:2000].tolist(), *HALVES.tolist(), 0.0, -0.0]:
        got, want = compiled.remainder(x, math.tau), math.remainder(x, math.tau)
        assert (got, math.copysign(1, got)) == (want, math.copysign(1, want))


def test_kernels_are_none_with_numba_switched_off_and_made_again_after(numba_switch):
    pytest.importorskip("numba", reason="the compiled kernels need the 'fast' extra")

    def twice(x, out):  # pragma: no cover - compiled
        for i in range(x.shape[0]):
            out[i] = 2.0 * x[i]

    kernels = compiled.Kernels({"twice": twice}, ["twice"])
    numba_switch(False)
    assert compiled.numba() is None and kernels() is None and compiled.ufunc(math.cos) is None
    numba_switch(True)
    out = np.empty(3)
    kernels()[0](np.arange(3.0), out)
    assert out.tolist() == [0.0, 2.0, 4.0]
