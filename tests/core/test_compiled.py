"""The compiled loops' building blocks: a formula compiled into a loop, the math primitives
numba compiles giving CPython's numbers bit for bit, and switching numba off."""

from __future__ import annotations

import bisect
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from opnav.core import compiled

rng = np.random.default_rng(0)
X = np.concatenate([rng.uniform(-40, 40, 20_000), rng.normal(0, 1e-6, 2_000), np.arange(-30, 31) * math.pi / 2])
Y = rng.uniform(-40, 40, X.size)
HALVES = np.arange(-60, 61) * (math.tau / 2)  # remainder's half-way cases, both signs of zero


def _bits(a) -> np.ndarray:
    return np.asarray(a, dtype=float).view(np.int64)


def _primitives(x, y, out):  # the math the formulas call, as a loop calls it
    for i in range(len(x)):
        out[0][i] = math.cos(x[i])
        out[1][i] = math.sin(x[i])
        out[2][i] = math.exp(x[i] / 4)
        out[3][i] = math.atan2(y[i], x[i])
        out[4][i] = (abs(x[i]) + 1.0) ** -0.5
        out[5][i] = math.degrees(x[i])
        out[6][i] = math.remainder(x[i] * 9, math.tau)


def _remainders(x, out):
    for i in range(x.shape[0]):
        out[i] = math.remainder(x[i], math.tau)


def _bisects(edges, x, out):
    for i in range(x.shape[0]):
        out[i] = bisect.bisect_right(edges, x[i])


_kernels = compiled.Kernels(globals(), ["_primitives", "_remainders", "_bisects"])


@pytest.fixture
def loops(numba_switch):
    pytest.importorskip("numba", reason="the compiled loops need the 'fast' extra")
    numba_switch(True)
    return _kernels()


def test_compiled_math_gives_cpythons_numbers_bit_for_bit(loops):
    out = np.empty((7, X.size))
    loops[0](X, Y, out)
    want = [[0.0] * X.size for _ in range(7)]
    _primitives(X.tolist(), Y.tolist(), want)
    np.testing.assert_array_equal(_bits(out), _bits(want))
    halves = np.empty(HALVES.size)
    loops[1](HALVES, halves)
    np.testing.assert_array_equal(_bits(halves), _bits([math.remainder(x, math.tau) for x in HALVES.tolist()]))


def test_compiled_bisect_right_is_bisects_on_every_edge(loops):
    edges = np.array([0.5, 1.5, 2.5, 4.0])
    x = np.concatenate([edges, np.nextafter(edges, -np.inf), np.nextafter(edges, np.inf), [-1.0, 0.0, 9.0]])
    out = np.empty(x.size, dtype=np.int64)
    loops[2](edges, x, out)
    assert out.tolist() == [bisect.bisect_right(edges.tolist(), v) for v in x.tolist()]


def test_remainder_is_cpythons_as_plain_python_too():
    for x in [*X[:2000].tolist(), *HALVES.tolist(), 0.0, -0.0]:
        got, want = compiled.remainder(x, math.tau), math.remainder(x, math.tau)
        assert (got, math.copysign(1, got)) == (want, math.copysign(1, want))


def test_a_formula_compiles_into_a_loop_and_stays_the_python_function(numba_switch):
    pytest.importorskip("numba", reason="the compiled loops need the 'fast' extra")

    def twice(x):
        return 2.0 * x

    def loop(x, out):
        for i in range(x.shape[0]):
            out[i] = twice(x[i])

    kernels = compiled.Kernels({"loop": loop}, ["loop"], formulas=[twice])
    numba_switch(False)
    assert compiled.numba() is None and kernels() is None and kernels.loops() == (loop,)
    numba_switch(True)
    out = np.empty(3)
    kernels()[0](np.arange(3.0), out)
    assert out.tolist() == [0.0, 2.0, 4.0] and type(twice).__name__ == "function"


LOOP_MODULE = """
import numpy as np
from opnav.core import compiled
from formula import shift

def _loop(x, out):
    for i in range(out.shape[0]):
        out[i] = shift(x[i])

kernels = compiled.Kernels(globals(), ["_loop"], formulas=[shift])
out = np.empty(1)
kernels()[0](np.zeros(1), out)
print(out[0])
"""


def test_a_formula_edited_in_another_module_is_compiled_again_not_taken_from_the_cache(tmp_path):
    """numba keys a loop's disk cache on the loop's own file: the loop's module keeps its
    cache unless the digest of what it compiles changed (`compiled.forget_stale`)."""
    pytest.importorskip("numba", reason="the compiled loops need the 'fast' extra")
    (tmp_path / "loop.py").write_text(LOOP_MODULE)

    def run(step: float) -> str:
        (tmp_path / "formula.py").write_text(f"def shift(x):\n    return x + {step}\n")
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path]), "OPNAV_NO_NUMBA": "0"}
        done = subprocess.run([sys.executable, "loop.py"], cwd=tmp_path, env=env, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        return done.stdout.strip()

    assert run(1.0) == "1.0"
    assert list((tmp_path / "__pycache__").glob("loop._loop-*.nbi"))  # cached on disk
    assert run(1.0) == "1.0"
    assert run(2.0) == "2.0"  # the loop's file did not change; the formula did


def _hypots(x, y, out):
    for i in range(x.shape[0]):
        out[i] = compiled.hypot(x[i], y[i])


_hypot_kernels = compiled.Kernels(globals(), ["_hypots"])


def hypot_cases() -> tuple[np.ndarray, np.ndarray]:
    """Coordinates of every magnitude (subnormals included), of one sign or both, and the
    special values against each other."""
    r = np.random.default_rng(3)
    n = 200_000
    spread = [r.normal(0, 1, n) * 10.0 ** r.integers(-323, 308, n) for _ in range(2)]
    tiny = [r.normal(0, 1, n) * 10.0 ** r.integers(-323, -300, n) for _ in range(2)]
    special = np.array([0.0, -0.0, 3.0, 4.0, math.inf, -math.inf, math.nan, 5e-324, 1e-310, 2.2250738585072014e-308])
    special = np.concatenate([special, [1.7976931348623157e308, -1e-300, 1e300]])
    sx, sy = np.meshgrid(special, special)
    x = np.concatenate([X, spread[0], tiny[0], r.uniform(-1e-3, 1e-3, n), sx.ravel()])
    y = np.concatenate([Y, spread[1], tiny[1], r.uniform(-20, 20, n), sy.ravel()])
    return x, y


def test_compiled_hypot_is_cpythons_bit_for_bit(numba_switch):
    pytest.importorskip("numba", reason="the compiled loops need the 'fast' extra")
    numba_switch(True)
    x, y = hypot_cases()
    out = np.empty(x.size)
    _hypot_kernels()[0](x, y, out)
    want = np.array(list(map(math.hypot, x.tolist(), y.tolist())))
    np.testing.assert_array_equal(_bits(out), _bits(want))


def test_the_hypot_port_is_cpythons_as_plain_python_too():
    x, y = hypot_cases()
    for a, b in zip(x[::25].tolist(), y[::25].tolist(), strict=True):
        got, want = compiled.vector_norm2(a, b), math.hypot(a, b)
        assert got == want or (math.isnan(got) and math.isnan(want)), (a, b)
