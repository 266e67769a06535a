"""Where the test suite's time goes: every XLA compile, per test (issue 30, the suite's time).

Runs pytest with this file as a plugin (``jax_log_compiles`` on; each process, xdist's
workers included, writes what it traced, lowered and compiled), then prints per test the
seconds of tracing, lowering and compiling, the small kernels compiled (under 0.3 s each:
a test or a function running its physics op by op, one kernel per primitive and shape),
and the candidates for a program compiled twice: a name one process compiled again with
the same argument types (the same function called with a NumPy array and with a jitted
episode's output, which is committed to its device, compiles once for each; two closures
of one name, e.g. two configs' ``episode``, are listed too), and a name compiled again for
argument types that differ only in being weakly typed (``jnp.full(shape, 3.0)`` is a weak
float, ``jnp.full(shape, 3.0, jnp.float64)`` not: the same program compiled twice). Usage::

    python benchmarks/compile_profile.py                     # the default run, -n 2
    python benchmarks/compile_profile.py tests/test_models.py -n 0 --top 10

Arguments other than ``--top`` go to pytest. A profile, not a timing: logging every compile
costs some seconds of its own.
"""

import argparse
import collections
import hashlib
import json
import logging
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

SMALL_S = 0.3
_ROWS: list = []
_CURRENT = {"test": None}


class _Recorder(logging.Handler):
    def emit(self, record: logging.LogRecord) -> None:
        message = record.getMessage()
        start = re.match(r"Compiling (\S+) with global shapes and types (.*)", message, re.S)
        if start:
            strong = re.sub(r", weak_type=True", "", start.group(2))
            types = "|".join(hashlib.md5(x.encode()).hexdigest() for x in (start.group(2), strong))
            _ROWS.append([_CURRENT["test"], "start", start.group(1), types, 0.0])
            return
        done = re.search(
            r"Finished (tracing|jaxpr to MLIR module conversion|XLA compilation of) (\S+)"
            r".* in ([\d.]+) sec",
            message,
        )
        if done:
            kind = {"tracing": "trace", "XLA compilation of": "compile"}.get(done.group(1), "lower")
            _ROWS.append([_CURRENT["test"], kind, done.group(2), "", float(done.group(3))])


def pytest_configure(config) -> None:
    import jax

    jax.config.update("jax_log_compiles", True)
    handler = _Recorder()
    for name in ("jax._src.dispatch", "jax._src.interpreters.pxla"):
        logger = logging.getLogger(name)
        logger.addHandler(handler)
        logger.setLevel(logging.DEBUG)
        logger.propagate = False  # not printed, not captured


def pytest_runtest_logstart(nodeid, location) -> None:
    _CURRENT["test"] = nodeid


def pytest_unconfigure(config) -> None:
    folder = os.environ.get("SRL_JAX_COMPILE_PROFILE")
    if folder:
        Path(folder, f"{os.getpid()}.json").write_text(json.dumps(_ROWS))


def summarise(folder: Path, top: int) -> None:
    per = collections.defaultdict(collections.Counter)
    totals = collections.Counter()
    twice = collections.Counter()
    twice_at = {}
    weak = collections.Counter()
    weak_at = {}
    for path in sorted(folder.glob("*.json")):
        seen, seen_strong, pending, pending_strong = set(), set(), None, None
        for test, kind, name, types, seconds in json.loads(path.read_text()):
            if kind == "start":
                exact, strong = types.split("|")
                pending, pending_strong = (name, exact), (name, strong)
                continue
            per[test][kind] += seconds
            totals[kind] += seconds
            if kind == "compile":
                if seconds < SMALL_S:
                    per[test]["small"] += 1
                    per[test]["small_s"] += seconds
                    totals["small"] += 1
                    totals["small_s"] += seconds
                elif pending in seen:
                    twice[test] += seconds
                    twice_at[test] = name
                elif pending_strong in seen_strong:
                    weak[test] += seconds
                    weak_at[test] = name
                seen.add(pending)
                seen_strong.add(pending_strong)
                pending = pending_strong = None
    print(
        f"all processes: tracing {totals['trace']:.0f} s, lowering {totals['lower']:.0f} s, "
        f"compiling {totals['compile']:.0f} s, of which {totals['small']:.0f} small kernels "
        f"(< {SMALL_S} s each) {totals['small_s']:.0f} s"
    )

    def table(title, key, rows):
        print(f"\n{title}")
        print(f"{'trace s':>8} {'lower s':>8} {'compile s':>10} {'small':>6} {'small s':>8}  test")
        for test, c in sorted(rows, key=key)[:top]:
            print(
                f"{c['trace']:8.1f} {c['lower']:8.1f} {c['compile']:10.1f} {c['small']:6.0f} "
                f"{c['small_s']:8.1f}  {test}"
            )

    items = list(per.items())
    table("by compile seconds", lambda kv: -kv[1]["compile"], items)
    table("by small kernels (op by op)", lambda kv: -kv[1]["small_s"], items)
    print("\nnames compiled again with the same argument types (over 0.3 s; maybe other closures)")
    for test, seconds in twice.most_common(top):
        print(f"{seconds:8.1f} s  {twice_at[test]}  {test}")
    print("\nnames compiled again for weakly typed arguments only (over 0.3 s)")
    for test, seconds in weak.most_common(top):
        print(f"{seconds:8.1f} s  {weak_at[test]}  {test}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--top", type=int, default=25, help="rows of each table")
    args, pytest_args = parser.parse_known_args()
    pytest_args = pytest_args or ["-n", "2"]
    here = Path(__file__).resolve().parent
    with tempfile.TemporaryDirectory() as folder:
        env = dict(os.environ, SRL_JAX_COMPILE_PROFILE=folder)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(here), env.get("PYTHONPATH")]))
        command = [sys.executable, "-m", "pytest", "-q", "-p", "compile_profile", "-p"]
        command += ["no:logging", "-p", "no:cacheprovider", *pytest_args]
        run = subprocess.run(command, cwd=here.parent, env=env, check=False)
        summarise(Path(folder), args.top)
    sys.exit(run.returncode)


if __name__ == "__main__":
    main()
