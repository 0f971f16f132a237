"""Whole-process comparison of two checkouts (and optionally the Waters jar), pairwise.

Usage::

    python bench/pairwise.py --a OLD_CHECKOUT --b NEW_CHECKOUT --runs 3 tline_5 agv auv-plant
    python bench/pairwise.py --a . --b . --waters-classpath "$CP" tline_5    # against Waters
    python bench/pairwise.py --a OLD --b NEW --counts-only all                # the counts only

A model is ``group/name`` or ``name`` of the repository's Waters collection
(``models/waters/*/name.wmod``), ``auv-plant`` (the twelve plants of
``models/auv/auv.wmod``), ``auv`` (all of its components), or ``all`` (every
Waters module).

Each run is one fresh process, as a user runs it:
``python -m verifier nonblocking FILE --json`` with ``PYTHONPATH`` set to
the checkout and byte-code caching on (``PYTHONDONTWRITEBYTECODE`` is removed
from the child's environment and one untimed run per checkout writes the
``__pycache__`` files first, as ``pip install`` and a user's first run do:
without them every run compiles the package's sources again, 0.15-0.3 s of
start-up that no installed copy pays), timed from outside (wall clock, user CPU seconds, and the peak resident memory of the
child from ``os.wait4``).  The runs alternate,
A B A B ..., so a change of load hits both sides alike; the medians are
reported.  The JSON documents of both sides must be equal apart from their
``seconds`` (and the seconds per phase in ``details``) (verdict, state and transition counts, the counterexample): a
difference is printed and the script exits 1.

With ``--waters-classpath`` the Waters monolithic conflict checker is run in
the same alternation (``java -cp CP net.sourceforge.waters.model.analysis.
CommandLineTool Monolithic ConflictChecker -noout FILE``) and the ratio
Waters / B is printed; nothing of Waters is part of this repository.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WATERS = ROOT / "models" / "waters"
AUV = ROOT / "models" / "auv" / "auv.wmod"
AUV_PLANTS = "G_*"  # the twelve plants (a glob of --components)


def resolve(name: str) -> list[tuple[str, list[str]]]:
    """``(label, arguments of verifier nonblocking)`` for a model name."""
    if name == "all":
        return [(str(p.relative_to(WATERS).with_suffix("")), [str(p)]) for p in sorted(WATERS.glob("*/*.wmod"))]
    if name == "auv-plant":
        return [(name, [str(AUV), "-c", AUV_PLANTS])]
    if name == "auv":
        return [(name, [str(AUV)])]
    if name.endswith(".wmod") and Path(name).is_file():  # a module file of its own (e.g. the AUV's plants)
        return [(Path(name).stem, [str(Path(name).resolve())])]
    hits = [WATERS / f"{name}.wmod"] if "/" in name else sorted(WATERS.glob(f"*/{name}.wmod"))
    hits = [h for h in hits if h.is_file()]
    if len(hits) != 1:
        sys.exit(f"error: model {name!r}: {'no' if not hits else 'more than one'} file in {WATERS}")
    return [(name, [str(hits[0])])]


def timed(cmd: list[str], env: dict, timeout: float, cwd: str | None = None) -> tuple[float, float, int, str]:
    """(wall seconds, user CPU seconds, peak RSS in KiB, stdout) of one child process (``os.wait4``: its own rusage)."""
    with tempfile.TemporaryFile("w+") as out:
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, env=env, cwd=cwd, stdout=out, stderr=subprocess.DEVNULL, text=True)
        deadline = t0 + timeout
        while True:
            pid, status, usage = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() > deadline:
                p.kill()
                pid, status, usage = os.wait4(p.pid, 0)
                break
            time.sleep(0.002)
        sec = time.perf_counter() - t0
        p.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        return sec, usage.ru_utime, usage.ru_maxrss, out.read()


def user_env(**extra: str) -> dict:
    """The environment of a user's shell: this one, with byte-code caching on (see the module note)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.update(extra)
    return env


def warm(checkout: str) -> None:
    """One untimed run of ``verifier --version`` and of a small check in ``checkout``: writes its byte code."""
    home = str(Path(checkout).resolve())
    small = str(WATERS / "simple" / "small_factory_2.wmod")
    for args in (["--version"], ["nonblocking", small, "--json"]):
        subprocess.run([sys.executable, "-m", "verifier", *args], env=user_env(PYTHONPATH=home), cwd=home,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)


def verifier_run(checkout: str, args: list[str], timeout: float):
    # run in the checkout: ``python -m`` puts the working directory first on sys.path
    home = str(Path(checkout).resolve())
    env = user_env(PYTHONPATH=home)
    cmd = [sys.executable, "-m", "verifier", "nonblocking", *args, "--json"]
    sec, cpu, rss, out = timed(cmd, env, timeout, cwd=home)
    try:
        doc = json.loads(out)
    except ValueError:
        doc = {"unparsed": out[-500:]}
    doc.pop("seconds", None)
    if isinstance(doc.get("details"), dict):
        phases = doc["details"].pop("phases", None) or {}  # (seconds per phase)
    else:
        phases = {}
    return sec, cpu, rss, doc, phases


def waters_run(cp: str, path: str, timeout: float):
    cmd = ["java", "-Xmx16g", "-cp", cp, "net.sourceforge.waters.model.analysis.CommandLineTool",
           "Monolithic", "ConflictChecker", "-noout", path]
    sec, cpu, rss, out = timed(cmd, user_env(), timeout)
    said = [ln for ln in out.splitlines() if re.search(r"\b(true|false) \(\d+ states", ln)]
    return sec, cpu, rss, said[0].strip() if said else (out.strip().splitlines() or [""])[-1]


def waters_says(line: str) -> tuple[bool | None, int | None]:
    """(verdict, states) of the Waters result line ``true (1280020 states, 11.821 s)``; None where absent.

    Waters stops its forward search at the first deadlock, so on a blocking model its count is partial."""
    m = re.search(r"\b(true|false) \((\d+) states", line)
    return (None, None) if m is None else (m.group(1) == "true", int(m.group(2)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+")
    ap.add_argument("--a", required=True, help="checkout A (the baseline)")
    ap.add_argument("--b", required=True, help="checkout B")
    ap.add_argument("--runs", type=int, default=2, help="runs per side (alternating)")
    ap.add_argument("--timeout", type=float, default=1800.0)
    ap.add_argument("--counts-only", action="store_true", help="one run per side, compare the documents only")
    ap.add_argument("--waters-classpath", default=None, metavar="CP")
    ap.add_argument("--extra", action="append", default=[], metavar="ARG",
                    help="an argument for both verifier sides (repeat), e.g. --extra=--stop-early")
    args = ap.parse_args()
    todo = [m for name in args.models for m in resolve(name)]
    runs = 1 if args.counts_only else args.runs
    bad = 0
    peer = args.waters_classpath is not None
    for checkout in {args.a, args.b}:
        warm(checkout)
    print("| model | states | transitions | verdict | A s (user) | B s (user) | A/B | B forward s | A MiB | B MiB |"
          + (" Waters says | Waters s (user) | Waters MiB | Waters/B wall | Waters/B user |" if peer else ""))
    print("|---|---:|---:|---|---:|---:|---:|---:|---:|---:|" + ("---|---:|---:|---:|---:|" if peer else ""))
    for label, vargs in todo:
        side = {"a": [], "b": [], "w": []}  # (wall, cpu, rss[, forward])
        docs: dict[str, set] = {"a": set(), "b": set()}
        for _ in range(runs):
            for key, checkout in (("a", args.a), ("b", args.b)):
                s, c, rss, doc, phases = verifier_run(checkout, vargs + args.extra, args.timeout)
                side[key].append((s, c, rss, phases.get("forward", float("nan"))))
                docs[key].add(json.dumps(doc, sort_keys=True))
            if peer and len(vargs) == 1:  # (a component selection has no Waters equivalent)
                s, c, rss, line = waters_run(args.waters_classpath, vargs[0], args.timeout)
                side["w"].append((s, c, rss, line))
        doc = json.loads(next(iter(docs["b"])))
        if docs["a"] != docs["b"] or len(docs["b"]) != 1:
            bad += 1
            print(f"MISMATCH {label}:\n  A {sorted(docs['a'])}\n  B {sorted(docs['b'])}", file=sys.stderr)
        med = {k: [statistics.median(x[i] for x in v) for i in range(2)] for k, v in side.items() if v}
        peak = {k: max(x[2] for x in v) // 1024 for k, v in side.items() if v}
        fwd = statistics.median(x[3] for x in side["b"])
        (a, ac), (b, bc) = med["a"], med["b"]
        row = (f"| {label} | {doc.get('states', '-'):,} | {doc.get('transitions', '-'):,} | {doc.get('verdict')} "
               f"| {a:.2f} ({ac:.2f}) | {b:.2f} ({bc:.2f}) | {a / b:.2f}x | {fwd:.2f} | {peak['a']} | {peak['b']} |")
        if peer and side["w"]:
            w, wc = med["w"]
            says = waters_says(side["w"][-1][3])
            if says[0] is not None and says[0] != (doc.get("verdict") == "pass"):
                bad += 1
                print(f"VERDICT MISMATCH {label}: Waters {side['w'][-1][3]!r}, verifier {doc.get('verdict')}", file=sys.stderr)
            row += (f" {'-' if says[0] is None else ('true' if says[0] else 'false')}"
                    f"{'' if says[1] is None else f', {says[1]:,} states'} | {w:.2f} ({wc:.2f}) | {peak['w']} "
                    f"| {w / b:.1f}x | {wc / bc:.1f}x |")
            print(f"  waters {label}: {side['w'][-1][3]}", file=sys.stderr)
        elif peer:
            row += " - | - | - | - | - |"
        print(row, flush=True)
    if bad:
        print(f"{bad} model(s) differ", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
