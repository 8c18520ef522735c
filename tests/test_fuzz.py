"""Fuzzing the five file-reading commands with damaged inputs (hypothesis).

Every example copies a small tree (a config, a polygon world, a MovingAI map and scenario,
a ROS map, a finished run directory, a finished sweep directory) into a fresh folder,
damages one file (truncation, byte flips, binary garbage, a number made huge, a value of
another type in TOML / YAML / JSON, a rewritten checkpoint) and runs one command on it,
in-process with click's CliRunner. It asserts what docs/reliability.md promises:

- the exit status is 0 (the damage left a valid input: a flipped byte in a comment), or
  1 or 2 (oracle's 1 is "some scenarios do not match", printed on stdout);
- stderr is empty, or ONE line `error: ...` naming the damaged file, never the raw
  `[Errno N]` text nor click's usage block;
- `opnav oracle --json`: a JSON document whose `ok` is the exit status;
- no traceback, no other exception than click's SystemExit;
- no file of the tree changed, appeared or vanished, except in the command's own fresh
  --out (and, for a resumed sweep, the damaged run's directory and the aggregates, which
  the sweep legitimately rewrites);
- no hang: every invocation is bounded by a SIGALRM deadline.

The same promises hold for seeds in lockstep with `--seeds` a few seeds or a text it
refuses, for `-o` values nested past every bound, and for a run's records swapped with
another run's or edited (a byte, a line, a value) under eval, report, compare and a resumed
sweep, which must leave every run of its manifest finished with its own config.

The process faults (the last section) hit real `opnav run --seeds 0-1` processes, one by
one and in lockstep, with kill -9, SIGTERM and a full disk (a real tmpfs), and check that no
round reported finished is lost.

Default mode is bounded (derandomized, a few examples per command: a few seconds each; each
fault at one fixed moment, held there by the gate plugin); `OPNAV_FUZZ=full` runs at least
500 fuzzed inputs per command (random, not derandomized) and 20 random moments per mode and
fault; `OPNAV_FUZZ_EXAMPLES=N` and `OPNAV_FUZZ_FAULTS=N` set the counts.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st

from opnav.cli import cli

FULL = os.environ.get("OPNAV_FUZZ") == "full"
EXAMPLES = int(os.environ.get("OPNAV_FUZZ_EXAMPLES", 500 if FULL else 12))
"""Examples per command; OPNAV_FUZZ_EXAMPLES=N sets another count."""
DEADLINE_S = 60 if FULL else 30
"""A generous bound for one invocation on a loaded 2-core machine; a valid input takes < 3 s."""

FUZZ = settings(
    max_examples=EXAMPLES,
    derandomize=not FULL,  # CI stability: the same examples every time in default mode
    database=None,
    phases=[Phase.explicit, Phase.generate],  # no shrinking: the failure report names the damage
    deadline=None,  # the per-invocation SIGALRM guard below bounds the time instead
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large],
)


def few(count: int) -> settings:
    """FUZZ with `count` examples in default mode (each one trains, or draws a report's
    figures: seconds each); the full count otherwise."""
    full = FULL or "OPNAV_FUZZ_EXAMPLES" in os.environ
    return settings(
        FUZZ,
        max_examples=EXAMPLES if full else count,
        suppress_health_check=[*FUZZ.suppress_health_check, HealthCheck.filter_too_much],
    )


ENV = {"OPNAV_LOAD_PLUGINS": ""}
FRESH = "fresh-out"

WORLD = (
    'name = "box"\nsize = [4, 4]\nstart = [1, 1]\ngoal = [3, 3]\n\n'
    "[[obstacles]]\npoints = [[2, 0.5], [2.5, 0.5], [2.5, 1.5]]\n"
)
TINY_MAP = "type octile\nheight 6\nwidth 8\nmap\n........\n..@@....\n..@@....\n........\n....T...\n........\n"
TINY_SCEN = "version 1\n0\ttiny.map\t8\t6\t0\t0\t7\t5\t10.24264069\n1\ttiny.map\t8\t6\t1\t0\t7\t0\t6.00000000\n"
ROS_YAML = (
    "image: m.pgm\nresolution: 0.5\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
)
CONFIG = 'seed = 3\n\n[procedure]\nepisodes = 2\n\n[world]\nname = "arena"\nscenario = "world.toml"\nmax_steps = 30\n'
SWEEP = (
    '[sweep]\nname = "s"\ndesign = "one-at-a-time"\nseeds = 1\n\n[base.procedure]\nepisodes = 2\n\n'
    '[base.world]\nname = "arena"\nscenario = "world.toml"\nmax_steps = 30\n\n'
    '[factors]\nselector = ["boltzmann", "epsilon-greedy"]\n'
)


def _pgm() -> str:
    rows = [" ".join("0" if r in (0, 5) or c in (0, 5) else "254" for c in range(6)) for r in range(6)]
    return "P2\n6 6\n255\n" + "\n".join(rows) + "\n"


class Hang(BaseException):
    """Raised by the SIGALRM guard: not an Exception, so neither opnav nor click catches it."""


@contextlib.contextmanager
def deadline(seconds: float):
    def _alarm(signum, frame):
        raise Hang(f"no result after {seconds} s")

    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@contextlib.contextmanager
def cwd(path: Path):
    old = os.getcwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(old)


def invoke(args: list[str]):
    with deadline(DEADLINE_S):
        return CliRunner().invoke(cli, args, env=ENV)


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    """The undamaged tree; every command below exits 0 on it."""
    root = tmp_path_factory.mktemp("fuzz-base")
    (root / "world.toml").write_text(WORLD)
    (root / "tiny.map").write_text(TINY_MAP)
    (root / "tiny.scen").write_text(TINY_SCEN)
    (root / "m.pgm").write_text(_pgm())
    (root / "m.yaml").write_text(ROS_YAML)
    (root / "config.toml").write_text(CONFIG)
    (root / "sweep.toml").write_text(SWEEP)
    with cwd(root):
        for args in (
            ["run", "-c", "config.toml", "--out", ".", "--name", "run", "-q"],
            ["run", "-c", "config.toml", "--seed", "4", "--out", ".", "--name", "run2", "-q"],
            ["sweep", "sweep.toml", "--out", "sw", "--backend", "serial", "-q"],
        ):
            r = invoke(args)
            assert r.exit_code == 0, (args, r.output, r.stderr)
    return root


# --------------------------------------------------------------------------- damage

HUGE = [b"99999999999999999999999", b"1e999", b"-1e999", b"9" * 400, b"-1", b"0", b"nan", b"1e308", b"-0.0", b"2**64"]
LITERALS = [
    b'"x"',
    b'""',
    b'[1, "a"]',
    b"true",
    b"[]",
    b"[[1]]",
    b"{}",
    b"-1",
    b"0",
    b"1e999",
    b"99999999999999999999999",
]
DEPTHS = [101, 5_000, 100_000]
"""How deep a nested value goes: just past opnav's bound, and past every parser's stack."""
JSON_VALUES = [None, "x", "", [], {}, True, -1, 0, 10**400, 1e308, float("nan"), [1, "a"], {"a": 1}]
NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE]-?\d+)?")


def _json_paths(value, path=()):
    yield path
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _json_paths(v, (*path, k))
    elif isinstance(value, list):
        for i, v in enumerate(value[:20]):
            yield from _json_paths(v, (*path, i))


def _json_replace(value, path, new):
    if not path:
        return new
    value[path[0]] = _json_replace(value[path[0]], path[1:], new)
    return value


@st.composite
def damage(draw, name: str, data: bytes) -> tuple[str, bytes]:
    """One damaged version of `data` (the contents of file `name`) and how it was damaged."""
    kinds = ["truncate", "flip", "garbage", "number", "empty"]
    if name.endswith((".toml", ".yaml", ".map", ".scen", ".pgm")):
        kinds.append("value")
    if name.endswith((".json", ".jsonl")):
        kinds += ["json", "json"]
    if name.endswith((".toml", ".yaml", ".json", ".jsonl")):
        kinds.append("nest")
    if name.endswith(".npz"):
        kinds += ["npz", "npz", "npz"]
    kind = draw(st.sampled_from(kinds))
    if kind == "truncate" and len(data) > 1:
        return kind, data[: draw(st.integers(0, len(data) - 1))]
    if kind == "flip" and data:
        out = bytearray(data)
        for _ in range(draw(st.integers(1, 4))):
            i = draw(st.integers(0, len(out) - 1))
            out[i] ^= draw(st.integers(1, 255))
        return kind, bytes(out)
    if kind == "number" and NUMBER.search(data):
        matches = list(NUMBER.finditer(data))
        m = matches[draw(st.integers(0, len(matches) - 1))]
        return kind, data[: m.start()] + draw(st.sampled_from(HUGE)) + data[m.end() :]
    if kind == "value":
        return kind, _replace_value(draw, data, draw(st.sampled_from(LITERALS)))
    if kind == "nest":
        return _damage_nest(draw, name, data)
    if kind == "json":
        return _damage_json(draw, name, data)
    if kind == "npz":
        return _damage_npz(draw, data)
    if kind == "garbage" or not data:
        return "garbage", draw(st.binary(min_size=1, max_size=300)) + b"\xff\xfe\x00"
    return "empty", b""


def nested(draw, syntax: str) -> tuple[str, bytes]:
    """A value nested `DEPTHS` deep, or any depth between, in `syntax` ("toml", "json", "yaml"): lists, tables
    (inline, or JSON objects, YAML flow maps) or both in turn; how it is nested."""
    depth = draw(st.one_of(st.sampled_from(DEPTHS), st.integers(DEPTHS[0], DEPTHS[-1])))
    shape = draw(st.sampled_from(["lists", "tables", "lists and tables"]))
    table = {"toml": (b"{a = ", b"}"), "json": (b'{"a": ', b"}"), "yaml": (b"{a: ", b"}")}[syntax]
    opens, closes = {
        "lists": (b"[", b"]"),
        "tables": table,
        "lists and tables": (b"[" + table[0], table[1] + b"]"),
    }[shape]
    return f"{shape} nested {depth} deep", opens * depth + b"1" + closes * depth


def _damage_nest(draw, name: str, data: bytes) -> tuple[str, bytes]:
    """A value, a whole document (a line of episodes.jsonl) or, in TOML, a table header
    (`[a.a.a...]`) nested past every bound."""
    syntax = "json" if name.endswith((".json", ".jsonl")) else "yaml" if name.endswith(".yaml") else "toml"
    if syntax == "toml" and draw(st.booleans()):
        depth = draw(st.sampled_from(DEPTHS[:2]))  # a header of 100,000 parts is 200 KB: 5,000 says as much
        return f"a table header {depth} deep", data + b"\n[" + b".".join([b"a"] * depth) + b"]\nx = 1\n"
    how, deep = nested(draw, syntax)
    if syntax == "json":
        lines = data.split(b"\n")
        lines[draw(st.integers(0, max(0, len(lines) - 2)))] = deep
        return how, b"\n".join(lines)
    return how, _replace_value(draw, data, deep)


def _replace_value(draw, data: bytes, new: bytes) -> bytes:
    """`data` with the value of one of its `key = value` / `key: value` lines replaced by `new`."""
    lines = data.split(b"\n")
    candidates = [i for i, line in enumerate(lines) if re.match(rb"\s*[\w.\"]+\s*[=:]", line)] or [0]
    i = draw(st.sampled_from(candidates))
    m = re.match(rb"\s*[\w.\"]+\s*[=:]", lines[i])
    lines[i] = (m.group(0) + b" " if m else b"") + new
    return b"\n".join(lines)


def _damage_json(draw, name: str, data: bytes) -> tuple[str, bytes]:
    """One value of a JSON (or JSON-lines) document replaced by an odd one."""
    text = data.decode()
    docs = text.splitlines() if name.endswith(".jsonl") else [text]
    j = draw(st.integers(0, len(docs) - 1))
    doc = json.loads(docs[j])
    paths = list(_json_paths(doc))
    path = paths[draw(st.integers(0, len(paths) - 1))]
    docs[j] = json.dumps(_json_replace(doc, path, draw(st.sampled_from(JSON_VALUES))))
    return f"json {list(path)}", ("\n".join(docs) + ("\n" if name.endswith(".jsonl") else "")).encode()


def _damage_npz(draw, data: bytes) -> tuple[str, bytes]:
    """One array of a checkpoint dropped, retyped, reshaped or made non-finite."""
    with np.load(io.BytesIO(data), allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    key = draw(st.sampled_from(sorted(arrays)))
    choice = draw(st.sampled_from(["drop", "int8", "complex", "nan", "inf", "shape", "scalar", "huge", "str"]))
    a = arrays[key]
    if choice == "drop":
        del arrays[key]
    elif choice == "int8":
        arrays[key] = a.astype(np.int8)
    elif choice == "complex":
        arrays[key] = a.astype(np.complex128)
    elif choice in ("nan", "inf", "huge"):
        b = a.astype(np.float64, copy=True)
        if b.size:
            b.flat[0] = {"nan": np.nan, "inf": np.inf, "huge": 1e308}[choice]
        arrays[key] = b
    elif choice == "shape":
        arrays[key] = np.zeros((3, 2, 1))
    elif choice == "scalar":
        arrays[key] = np.array(5.0)
    else:
        arrays[key] = np.array(["x", "y"])
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return f"npz {key} {choice}", buf.getvalue()


# --------------------------------------------------------------------------- the check


def tree_hashes(root: Path, skip: tuple[str, ...]) -> dict[str, str]:
    out = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        if p.is_file() and not any(rel == s or rel.startswith(s + "/") for s in skip):
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def damage_one(data, root: Path, target: str) -> str:
    """Damage the file `target` under `root` in place; how."""
    path = root / target
    how, damaged = data.draw(damage(path.name, path.read_bytes()), label=f"damage of {target}")
    path.write_bytes(damaged)
    return how


def check(
    base: Path,
    target: str,
    args: list[str],
    data,
    allowed: tuple[str, ...] = (),
    spoil: Callable[[Any, Path, str], str] = damage_one,
    names: tuple[str, ...] = (),
    then: Callable[[Path, Any, str], None] | None = None,
):
    """Spoil `target` in a copy of `base` (damage it, by default), run `args` there, check
    the promises, then `then(root, result, said)` if given; the result. An error line names
    the target, its file, or one of `names`."""
    work = Path(tempfile.mkdtemp(prefix="opnav-fuzz-"))
    try:
        root = work / "t"
        shutil.copytree(base, root)
        path = root / target
        how = spoil(data, root, target)
        (root / FRESH).mkdir()  # the command's own fresh --out (eval wants its folder to exist)
        skip = (FRESH, *allowed)
        before = tree_hashes(root, skip)
        with cwd(root):
            try:
                r = invoke(args)
            except Hang as exc:
                pytest.fail(f"{' '.join(args)} hung on {target} ({how}): {exc}")
        after = tree_hashes(root, skip)
        said = f"opnav {' '.join(args)} on {target} damaged by {how}:\nstdout {r.stdout[-2000:]}\nstderr {r.stderr}"
        assert r.exception is None or isinstance(r.exception, SystemExit), said + f"\nexception {r.exception!r}"
        assert "Traceback" not in r.output and "Traceback" not in r.stderr, said
        assert "[Errno" not in r.stderr and "Usage:" not in r.stderr, said  # the raw OS text, click's block
        assert r.exit_code in (0, 1, 2), said
        lines = r.stderr.strip().splitlines()
        if (r.exit_code != 0 or lines) and not (args[0] == "oracle" and r.exit_code == 1 and not lines):
            # (an oracle mismatch exits 1 with its report on stdout)
            assert len(lines) == 1 and lines[0].startswith("error: "), said
            # A ROS map's image is named through the .yaml that names it.
            named = (path.name, target, *names, *(["m.yaml"] if path.name == "m.pgm" else []))
            assert any(name in lines[0] for name in named), said
        assert before == after, said + f"\nchanged: {sorted(set(before.items()) ^ set(after.items()))}"
        if then is not None:
            then(root, r, said)
        return r
    finally:
        shutil.rmtree(work, ignore_errors=True)


# --------------------------------------------------------------------------- per command

RUN_CASES = {
    "polygon": (["config.toml", "world.toml"], []),
    "movingai": (["tiny.map", "tiny.scen"], ["-o", "world.scenario=tiny.map", "-o", "world.scen=tiny.scen"]),
    "ros": (["m.yaml", "m.pgm"], ["-o", "world.scenario=m.yaml", "-o", "world.start=[1,1]", "-o", "world.goal=[2,2]"]),
}
RUN_TARGETS = [(case, t) for case, (targets, _) in RUN_CASES.items() for t in targets]


@FUZZ
@given(case=st.sampled_from(RUN_TARGETS), data=st.data())
def test_fuzz_run(base, case, data):
    which, target = case
    extra = RUN_CASES[which][1]
    check(base, target, ["run", "-c", "config.toml", *extra, "--out", FRESH, "-q"], data)


def _sweep_run_files(base: Path) -> list[str]:
    return sorted(p.relative_to(base).as_posix() for p in (base / "sw").rglob("*") if p.is_file())


@FUZZ
@given(data=st.data())
def test_fuzz_sweep(base, data):
    targets = ["sweep.toml", "world.toml", *_sweep_run_files(base)]
    target = data.draw(st.sampled_from(targets), label="target")
    if not target.startswith("sw/"):  # a damaged sweep or world file: validated, nothing run
        check(
            base,
            target,
            ["sweep", target if target == "sweep.toml" else "sweep.toml", "--out", FRESH, "--dry-run"],
            data,
        )
        return
    # A damaged sweep directory, resumed for real: the damaged run may be rerun, the
    # aggregates rewritten; nothing else may change.
    parts = target.split("/")
    allowed = ("sw/aggregate.csv", "sw/aggregate.json", "/".join(parts[:3]) if parts[1] == "runs" else "sw/runs")
    args = ["sweep", "sweep.toml", "--out", "sw", "--backend", "serial", "-q"]
    if target != "sw/sweep.json":
        check(base, target, args, data, allowed)
        return
    # sweep.json with a run id or an input digest changed is the same sweep of edited
    # inputs (row 84): resumed, the manifest is rewritten as it is; refused, left as it was.
    damaged: list[bytes] = []

    def spoil(data, root: Path, target: str) -> str:
        how = damage_one(data, root, target)
        damaged.append((root / target).read_bytes())
        return how

    def then(root: Path, r, said: str) -> None:
        now = (root / target).read_bytes()
        assert now == ((base / target).read_bytes() if r.exit_code == 0 else damaged[0]), said + "\nsweep.json"

    check(base, target, args, data, (*allowed, target), spoil=spoil, then=then)


@few(4)
@given(data=st.data())
def test_fuzz_report(base, data):
    run_files = sorted(p.relative_to(base).as_posix() for p in (base / "run").iterdir() if p.is_file())
    target = data.draw(st.sampled_from(run_files + _sweep_run_files(base)), label="target")
    directory = target.split("/")[0]
    check(base, target, ["report", directory, "--out", FRESH, "--no-animation"], data)


EVAL_CASES = {
    "polygon": (
        ["run/checkpoint.npz", "run/config.toml", "world.toml"],
        ["--world-file", "world.toml"],
    ),
    "movingai": (
        ["tiny.map", "tiny.scen", "run/checkpoint.npz"],
        ["--world-file", "tiny.map", "--scen", "tiny.scen", "-o", "world.map_resolution=1"],
    ),
    "ros": (["m.yaml", "m.pgm"], ["--world-file", "m.yaml", "--start", "1,1", "--goal", "2,2"]),
}
EVAL_TARGETS = [(case, t) for case, (targets, _) in EVAL_CASES.items() for t in targets]


@FUZZ
@given(case=st.sampled_from(EVAL_TARGETS), data=st.data())
def test_fuzz_eval(base, case, data):
    which, target = case
    extra = EVAL_CASES[which][1]
    check(base, target, ["eval", "run", *extra, "-o", "world.max_steps=30", "--out", f"{FRESH}/e.json"], data)


@FUZZ
@given(target=st.sampled_from(["tiny.map", "tiny.scen"]), as_json=st.booleans(), data=st.data())
def test_fuzz_oracle(base, target, as_json, data):
    """The table or `--json`; a JSON answer (exit 0 or 1) parses and its `ok` is the exit status."""
    args = ["oracle", "tiny.map", "--scen", "tiny.scen", *(["--json"] if as_json else [])]
    r = check(base, target, args, data)
    if as_json and r.exit_code in (0, 1) and not r.stderr:
        assert json.loads(r.stdout)["ok"] == (r.exit_code == 0), r.stdout


def test_the_undamaged_tree_passes_every_command(base):
    """The fuzz tests' baseline: on the undamaged tree every command exits 0."""
    with cwd(base):
        for args in (
            ["run", "-c", "config.toml", "--out", str(base / FRESH), "-q"],
            [
                "eval",
                "run",
                "--world-file",
                "world.toml",
                "-o",
                "world.max_steps=30",
                "--out",
                f"{base / FRESH}/e.json",
            ],
            ["oracle", "tiny.map", "--scen", "tiny.scen"],
        ):
            r = invoke(args)
            assert r.exit_code == 0, (args, r.output, r.stderr)
    shutil.rmtree(base / FRESH)


SEED_PART = st.one_of(
    st.integers(0, 10**30).map(str),
    st.tuples(st.integers(0, 10**30), st.integers(0, 10**30)).map(lambda r: f"{min(r)}-{max(r)}"),
    st.integers(21, 5000).map(lambda n: "9" * n),
    st.text("0123456789-, x", max_size=12),
)


@FUZZ
@given(text=st.lists(SEED_PART, min_size=1, max_size=4).map(",".join))
def test_fuzz_seed_ranges(text):
    """`--seeds` of any size: at most MAX_RUNS seeds, each named once, or one line naming
    --seeds (never MemoryError, OverflowError, or a ValueError of a 5,000-digit number)."""
    from opnav.core.config import MAX_RUNS
    from opnav.core.errors import ConfigError
    from opnav.core.lockstep import parse_seeds

    with deadline(DEADLINE_S):
        try:
            seeds = parse_seeds(text)
        except ConfigError as exc:
            assert str(exc).startswith("--seeds: ") and "\n" not in str(exc), exc
            return
    assert 0 < len(seeds) <= MAX_RUNS and len(set(seeds)) == len(seeds)
    assert all(0 <= s < 2**64 + 10**20 for s in seeds)  # 20 digits; the config refuses beyond 2**64 - 1


# --------------------------------------------------------------------------- lockstep, nesting


@st.composite
def seed_text(draw) -> str:
    """`--seeds` for a command that trains: a few seeds, or a text it refuses (a range of
    more seeds than a command may run, a seed beyond 64 bits, a reversed range, garbage)."""
    from opnav.core.errors import ConfigError
    from opnav.core.lockstep import parse_seeds

    if draw(st.booleans()):
        return draw(st.sampled_from(["0-1", "1,3", "2-3", "0,2-3", "18446744073709551615"]))
    text = draw(st.lists(SEED_PART, min_size=1, max_size=4).map(",".join))
    with contextlib.suppress(ConfigError):
        assume(len(parse_seeds(text)) <= 4)  # a valid range of thousands of seeds would train them all
    return text


def _every_seed_finished(seeds: str, name: str) -> Callable[[Path, Any, str], None]:
    def then(root: Path, r, said: str) -> None:
        from opnav.core import records
        from opnav.core.lockstep import parse_seeds

        if r.exit_code == 0:
            for seed in parse_seeds(seeds):
                assert records.run_problem(root / FRESH / f"{name}-s{seed}") is None, said

    return then


@few(6)
@given(target=st.sampled_from(["config.toml", "world.toml"]), seeds=seed_text(), data=st.data())
def test_fuzz_lockstep(base, target, seeds, data):
    """Seeds in lockstep on a damaged config or world file, `--seeds` a few seeds or one of
    the texts it refuses: the promises of every command, and when it exits 0 every seed's
    run directory is finished."""
    args = ["run", "-c", "config.toml", "--seeds", seeds, "--batch", "lockstep", "--out", FRESH, "--name", "l", "-q"]
    check(base, target, args, data, names=("--seeds",), then=_every_seed_finished(seeds, "l"))


OVERRIDDEN = ["world.turns_deg", "world.start", "selector.t0", "sensor.angles_deg", "state_editor.obstacle_edges"]


@few(6)
@given(key=st.sampled_from(OVERRIDDEN), lockstep=st.booleans(), data=st.data())
def test_fuzz_nested_overrides(base, key, lockstep, data):
    """A `-o KEY=VALUE` whose value is nested past every bound (lists, inline tables, both),
    one run or two seeds in lockstep: one line naming the option."""
    how, value = nested(data.draw, "toml")
    seeds = ["--seeds", "0-1", "--batch", "lockstep"] if lockstep else []
    args = ["run", "-c", "config.toml", "-o", f"{key}={value.decode()}", *seeds, "--out", FRESH, "-q"]
    check(base, "config.toml", args, data, spoil=lambda data, root, target: f"-o {key}= {how}", names=(key,))


# --------------------------------------------------------------------------- swapped or edited records

RECORDS = ["config.toml", "episodes.jsonl", "summary.json", "checkpoint.npz"]
"""The files of a run directory that eval, report and a sweep's resume read back."""


@st.composite
def edit(draw, name: str, data: bytes) -> tuple[str, bytes]:
    """An edit a person (or a tool) might make to a run's record: a byte flipped, a line
    dropped, a number changed to another plausible one (a checkpoint: one learned value)."""
    kind = draw(st.sampled_from(["flip a byte", "drop a line", "change a value"]))
    if kind == "change a value" and name.endswith(".npz"):
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
        key = draw(st.sampled_from(sorted(arrays)))
        if arrays[key].size and arrays[key].dtype.kind == "f":
            arrays[key].flat[draw(st.integers(0, arrays[key].size - 1))] = draw(st.floats(-10, 10))
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        return f"checkpoint {key} changed", buf.getvalue()
    if kind == "change a value" and NUMBER.search(data):
        matches = list(NUMBER.finditer(data))
        m = matches[draw(st.integers(0, len(matches) - 1))]
        number = str(draw(st.one_of(st.integers(0, 400), st.floats(0, 10).map(lambda x: round(x, 3))))).encode()
        return f"a value changed to {number.decode()}", data[: m.start()] + number + data[m.end() :]
    lines = data.split(b"\n")
    if kind == "drop a line" and len(lines) > 1 and not name.endswith(".npz"):
        i = draw(st.integers(0, len(lines) - 1))
        return f"line {i + 1} dropped", b"\n".join(lines[:i] + lines[i + 1 :])
    out = bytearray(data)
    i = draw(st.integers(0, len(out) - 1))
    out[i] ^= draw(st.integers(1, 255))
    return f"byte {i} flipped", bytes(out)


def edit_one(data, root: Path, target: str) -> str:
    """A spoil: `target` edited in place; how."""
    path = root / target
    how, edited = data.draw(edit(path.name, path.read_bytes()), label=f"edit of {target}")
    path.write_bytes(edited)
    return how


def swap_or_edit(peer: Callable[[str], str]) -> Callable[[Any, Path, str], str]:
    """A spoil: `target` swapped with the same file of another run (`peer(target)`), or edited."""

    def spoil(data, root: Path, target: str) -> str:
        if not data.draw(st.booleans(), label="swap"):
            return edit_one(data, root, target)
        path, other = root / target, root / peer(target)
        mine, theirs = path.read_bytes(), other.read_bytes()
        path.write_bytes(theirs)
        other.write_bytes(mine)
        return f"swapped with {peer(target)}"

    return spoil


RUN_SPOIL = swap_or_edit(lambda target: target.replace("run/", "run2/", 1))
RUN_RECORDS = [f"run/{name}" for name in RECORDS]


@few(3)
@given(target=st.sampled_from(RUN_RECORDS), data=st.data())
def test_fuzz_edited_eval(base, target, data):
    args = ["eval", "run", "--world-file", "world.toml", "-o", "world.max_steps=30", "--out", f"{FRESH}/e.json"]
    check(base, target, args, data, spoil=RUN_SPOIL, names=("run/", "run2/"))


@few(2)
@given(target=st.sampled_from(RUN_RECORDS), data=st.data())
def test_fuzz_edited_report(base, target, data):
    check(base, target, ["report", "run", "--out", FRESH, "--no-animation"], data, spoil=RUN_SPOIL, names=("run/",))


@few(2)
@given(data=st.data())
def test_fuzz_edited_compare(base, data):
    """A run's config.toml edited, or swapped with another's, given to `opnav compare`."""
    args = ["compare", "run/config.toml", "run2/config.toml", "--out", FRESH]
    check(base, "run/config.toml", args, data, spoil=RUN_SPOIL, names=("run2/config.toml",))


def _manifest_runs(sweep_dir: Path) -> set[str]:
    manifest = json.loads((sweep_dir / "sweep.json").read_text())
    return {run["id"] for point in manifest["points"] for run in point["runs"]}


def _identity(run: Path) -> dict[str, Any]:
    from opnav.core import records

    return {k: v for k, v in records.read_toml(run / "config.toml")[1].items() if k not in ("out", "name")}


def _resumed_whole(base: Path, edited_world: bool) -> Callable[[Path, Any, str], None]:
    """After a resume that exits 0: every run of the manifest is finished, its config is its
    run's (a swapped or edited run was rerun); an edited world file gave every run a new id."""

    def then(root: Path, r, said: str) -> None:
        from opnav.core import records

        if r.exit_code != 0:
            return
        ids, before = _manifest_runs(root / "sw"), _manifest_runs(base / "sw")
        for run_id in ids:
            run = root / "sw" / "runs" / run_id
            assert records.run_problem(run) is None, said + f"\n{run_id}: {records.run_problem(run)}"
            if run_id in before:  # the run's config, but for its out and name (its folder says them)
                assert _identity(run) == _identity(base / "sw/runs" / run_id), said + f"\n{run_id}: another config"
        changed = (root / "world.toml").read_bytes() != (base / "world.toml").read_bytes()
        assert not (edited_world and changed and ids & before), said + "\nan edited world file kept its run ids"

    return then


@few(3)
@given(data=st.data())
def test_fuzz_edited_sweep(base, data):
    """A finished sweep whose run has a record swapped with another run's or edited, or whose
    world file was edited, resumed: the damaged runs are rerun (rows 47, 84-86)."""
    runs = sorted(p.name for p in (base / "sw" / "runs").iterdir() if p.is_dir())
    targets = ["world.toml", *(f"sw/runs/{run}/{name}" for run in runs for name in RECORDS)]
    target = data.draw(st.sampled_from(targets), label="target")
    args = ["sweep", "sweep.toml", "--out", "sw", "--backend", "serial", "-q"]
    if target == "world.toml":  # the runs' ids hash it: rerun under new ids, sweep.json rewritten
        check(base, target, args, data, ("sw",), spoil=edit_one, then=_resumed_whole(base, True))
        return
    run = target.split("/")[2]
    other = next(r for r in runs if r != run)
    spoil = swap_or_edit(lambda target: target.replace(run, other, 1))
    allowed = ("sw/aggregate.csv", "sw/aggregate.json", f"sw/runs/{run}", f"sw/runs/{other}")
    check(base, target, args, data, allowed, spoil=spoil, names=("sw/runs/",), then=_resumed_whole(base, False))


# --------------------------------------------------------------------------- process faults

FAULT_MOMENTS = int(os.environ.get("OPNAV_FUZZ_FAULTS", 20))
"""Random moments per mode and fault in full mode; default mode acts at one fixed moment each."""
FAULTS = ["kill -9", "SIGTERM", "disk full"]
BATCHES = ["one-by-one", "lockstep"]
GATED = {
    # (fault, batch): (the seed held, where), a moment no other test of the fault holds at
    ("kill -9", "one-by-one"): ("1", "episode"),  # seed 0 finished, seed 1 after its first round
    ("kill -9", "lockstep"): ("1", "run-end"),  # seed 0's files written, seed 1's not yet
    ("SIGTERM", "one-by-one"): ("0", "run-end"),  # seed 0's final writes, seed 1 not begun
    ("SIGTERM", "lockstep"): ("0", "episode"),  # inside a round: seed 0 has finished it, seed 1 not
}
FAULT_ENV = {**os.environ, "OPNAV_LOAD_PLUGINS": "", "COLUMNS": "200"}


def whole_lines(path: Path) -> list[bytes]:
    """The rounds a run has reported finished: the whole lines of its episodes.jsonl (a last
    piece without its newline is a round being written)."""
    try:
        return path.read_bytes().split(b"\n")[:-1]
    except FileNotFoundError:
        return []


def reported(out: Path) -> dict[str, list[bytes]]:
    return {p.parent.name: whole_lines(p) for p in out.glob("*/episodes.jsonl")}


def start_seeds(out: Path, world: Path, batch: str, episodes: int, env: dict[str, str]) -> subprocess.Popen:
    args = ["--seeds", "0-1", "--batch", batch, "--episodes", str(episodes), "--name", "r", "-q"]
    world_args = ["-o", f"world.scenario={world}", "-o", "world.max_steps=5"]
    return subprocess.Popen(
        [sys.executable, "-m", "opnav", "run", "--out", str(out), *args, *world_args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def check_kept(out: Path, seen: dict[str, list[bytes]], fault: str, rc: int, err: str, said: str) -> None:
    """0 lost finished rounds: every round reported before the fault is still there, whole
    and in its place; every summary counts its run's rounds; after SIGTERM and a full disk
    every run directory has its summary and no temporary; the exit status is the fault's."""
    from opnav.core import records

    said = f"{said}: exit {rc}\n{err[-3000:]}"
    assert "Traceback" not in err, said
    lines = err.strip().splitlines()
    # (exit 0: the run had ended before the fault came; killed by SIGTERM itself: it came as
    # the interpreter ended, its handlers gone, every run's files written)
    if fault == "kill -9":
        assert rc in (0, -signal.SIGKILL), said
    elif rc == -signal.SIGTERM:
        assert all(records.run_problem(p) is None for p in out.iterdir() if p.is_dir()), said
    elif fault == "SIGTERM":
        assert rc in (0, 143) and (rc == 0 or lines[-1] == "terminated"), said
    else:
        assert rc in (0, 1) and (rc == 0 or (len(lines) == 1 and "disk full" in lines[0])), said
    for name, before in seen.items():
        assert whole_lines(out / name / "episodes.jsonl")[: len(before)] == before, f"{said}\n{name}: rounds lost"
    for run in (p for p in out.iterdir() if p.is_dir()):
        torn: list[str] = []
        episodes = records.read_episodes(run / "episodes.jsonl", torn) if (run / "episodes.jsonl").exists() else []
        summary = records.read_summary(run)
        if summary is not None:
            assert records.episode_count_problem(run, summary, episodes) is None, said
        if fault != "kill -9":
            assert summary is not None and not torn, f"{said}\n{run.name}: no summary, or a torn line"
            assert not list(run.glob(".*.tmp")), f"{said}\n{run.name}: a temporary left"


def next_run_leaves_no_temporary(out: Path, world: Path, said: str) -> None:
    r = CliRunner().invoke(
        cli,
        ["run", "--out", str(out), "--name", "next", "--episodes", "1", "-q", "-o", f"world.scenario={world}"],
        env=ENV,
    )
    assert r.exit_code == 0, f"{said}\nthe next run: {r.output}"
    assert not list(out.glob("*/.*.tmp")) and not list(out.glob(".*.tmp")), f"{said}\nthe next run left temporaries"


Faulted = tuple[int, str, dict[str, list[bytes]], str]
"""A faulted run's exit status, stderr, the rounds it had reported just before, the moment."""


def fault_at_random(out: Path, world: Path, batch: str, fault: str, rng: random.Random) -> Faulted:
    """A run of two seeds (40 rounds each) hit by `fault` at a moment `rng` draws: a delay
    after its first run directory appears, or (disk full) the size of the disk."""
    proc = start_seeds(out, world, batch, 2000 if fault == "disk full" else 40, FAULT_ENV)
    seen: dict[str, list[bytes]] = {}
    moment = "when the disk filled"
    try:
        if fault == "disk full":
            while proc.poll() is None:
                seen = reported(out)  # the last look before the disk filled
                time.sleep(0.001)
        else:
            deadline = time.monotonic() + 300  # against a hang only: the moment is the delay below
            while not any(out.glob("*/config.toml")) and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.001)
            delay = rng.uniform(0, 1.5)
            time.sleep(delay)
            moment = f"{delay:.3f} s after the first config.toml"
            seen = reported(out)
            proc.send_signal(signal.SIGKILL if fault == "kill -9" else signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    return proc.returncode, err, seen, moment


def fault_at_the_gate(out: Path, world: Path, batch: str, fault: str, gate) -> Faulted:
    seeds, at = GATED[fault, batch]
    proc = start_seeds(out, world, batch, 3, gate.env(seeds, at))
    try:
        gate.wait_held(1, proc)
        seen = reported(out)
        proc.send_signal(signal.SIGKILL if fault == "kill -9" else signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    return proc.returncode, err, seen, f"held at seed {seeds}'s {at}"


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="signals a real opnav process")
@pytest.mark.parametrize("batch", BATCHES)
@pytest.mark.parametrize("fault", FAULTS)
def test_fuzz_process_faults_lose_no_finished_round(tmp_path, box_world, gate, tmpfs, fault, batch):
    """`kill -9`, SIGTERM and a full disk hitting `opnav run --seeds 0-1`, one by one and in
    lockstep. Default mode: one fixed moment each (held there by the gate; the disk's size,
    which fills at the same round every time); `OPNAV_FUZZ=full`: FAULT_MOMENTS random
    moments each. Every round reported finished is kept (`check_kept`), and the next run
    into the same --out leaves no temporary."""
    rng_seed = random.randrange(2**32)
    rng = random.Random(rng_seed)
    for moment in range(FAULT_MOMENTS if FULL else 1):
        said = f"{fault}, {batch}, moment {moment} of random seed {rng_seed}"
        if fault == "disk full":
            size = rng.randrange(64 * 1024, 512 * 1024) if FULL else 200 * 1024
            out = tmpfs(size) / "out"
            rc, err, seen, _ = fault_at_random(out, box_world, batch, fault, rng)
            check_kept(out, seen, fault, rc, err, f"{said}, a disk of {size} bytes")
            continue
        out = tmp_path / f"out-{moment}"
        if FULL:
            rc, err, seen, when = fault_at_random(out, box_world, batch, fault, rng)
        else:
            rc, err, seen, when = fault_at_the_gate(out, box_world, batch, fault, gate)
        check_kept(out, seen, fault, rc, err, f"{said}, {when}")
        next_run_leaves_no_temporary(out, box_world, said)
