"""Certificates of a check run, and certification of a change against a baseline.

Idea
----
A *certificate* (``certificate.json``, format ``verifier-check-certificate``)
records what a run of the checks of a property file established: the
SHA-256 of every input file (the property file, every model, and the policy
and mission files of mission checks), the tool
version, every check's specification, verdict and figures (states,
transitions), its counterexample and, for checks decided by the SAT engine,
its proof certificate (:mod:`verifier.sat.certificate`, copied next to the
certificate).  The models are *copied* next to it (``models/<file>``), so a
later run can be compared with exactly what was certified::

    reports/auv/certificate.json
    reports/auv/models/auv.wmod          # the certified model, byte for byte
    reports/auv/proofs/<check>.json      # proof certificates, if any
    reports/auv/index.html               # the HTML report of the run

Paths inside the certificate are relative to its directory.

*Certification* (:func:`compare`, the ``verifier certify`` command) re-runs
the checks, then compares with the baseline certificate:

* a check whose verdict got worse (order pass = mismatch > unknown > fail >
  error) is a regression: not certified, whatever ``accept`` says;
* a check that a bound (``--limit-states``, ``--timeout``, memory) left
  ``unknown`` where the baseline had a verdict is *undecided*, and so is a
  behaviour diff that a bound stopped: not certified, exit 3 (unknown), never
  exit 1 -- a bound is not a regression;
* a check of the baseline that is gone, and a model whose closed-loop
  behaviour changed (:func:`verifier.explicit.diff.diff_models` between the copy and
  the current file: a witness string in L or Lm, either direction), are
  changes: not certified unless ``accept``;
* figures that changed (states, transitions; compared only when both runs
  enumerated the state space, ``counted``) are their own category, *figures
  changed*, with the old and new numbers: not a verdict change, reported
  only; so are models that changed without changing behaviour;
* for mission checks, when the model, policy, mission or setup options differ
  from the certified copies (``inputs/<file>``), the two joint systems
  plants || supervisors || manager are compared
  (:func:`verifier.mission.diff.diff_joint`, witnesses replayed by the
  reference simulator): a behaviour change there counts like a model's.

*Audit* (:func:`audit`, ``verifier certificate audit``) re-validates a
certificate without trusting it: its shape (:func:`load_baseline`: every
field has its type), the copies' hashes, every check's recorded specification
against the property file when that file still has its recorded hash, every
counterexample replayed on the copied model (compiled with the check's
module parameters, ``params``) and its claim judged as a check run judges it
(:func:`verifier.checks.runners.confirm_claim`: the independent replay of
:mod:`verifier.model.trace` within the reference budget, then a livelock too big
for it settled by a search other than the engine the record names -- the BDD
fixpoints of :mod:`verifier.bdd.settle` or the explicit search; a claim no search
settles within the audit's ``timeout`` is *undecided*, exit 3, never ``ok``),
every proof certificate *bound* to its check and then validated through
:func:`verifier.checks.proofs.validate_certificate` (the SAT engine's
independent checkers) and, with ``rerun``, every check run again on the copies
with verdicts and figures compared.  Counterexamples over synthesised
components (the local supervisors of a ``local-modular`` nonconflict check)
cannot be replayed on the model file and are reported as skipped.  A
mission-generic check's counterexample (``mission = "any"``) carries its
concrete mission (``setup.mission_text``): the audit checks that the mission is
of the check's class of missions and has the reference simulator replay the
trace on it with the certified model, policy and environment copies.

A valid proof of *another* property proves nothing about a check, so the
binding comes first: the proof's property kind must be the one the check's
kind is proved by (:data:`PROOF_KINDS`), its predicate the check's, its plants
and specifications those the check selects from the model copy, its model the
certified copy with the copy's SHA-256; a mission proof's policy and mission
must be the certified copies of the check's inputs, with the check's
supervisors, ``via``, nominal events, ``wait_for`` and plan order; a
mission-generic proof (:mod:`verifier.mission.generic_certificate`) must be
of the check's class of missions, ``via``, nominal events, ``wait_for``,
``assume``/``from``, policy and environment copies; a proof with a battery
(:mod:`verifier.mission.replan_certificate`) of the check's battery figures,
margin, replanning, monitor, plan order and consumption copy (and goal, ``via``,
``wait_for``, ``assume``/``from`` for the liveness kinds and no-stall); a
mission-generic check in the direction such a proof establishes (a pass; a
``mission-reachable`` fail) must carry one, and so must a pass with a battery
of a kind that has a certificate (``REPLAN_CERT_KINDS``).  A check
the SAT engine decided in the direction a proof establishes (a PASS; for
``mission-reachable`` the goal proved unreachable) must carry its proof
(k-induction proofs of mission kinds, which have no certificate format, are
reported as skipped).  Explicit-engine verdicts rest on the exhaustive search
and are re-established only by ``rerun``.

*Determinism*: a baseline records no timing (``seconds``, ``*_seconds``,
``phases`` of the details; the engine's time in proof copies) and no path
outside its folder: proof copies name the model, policy and mission copies
relatively and carry no ``absolute`` path.  The same property file certified
twice gives the same ``certificate.json`` but for ``created``.

Models of the baseline and of the current run are paired by path, then by
file name, then -- if exactly one of each is left -- with each other (so a
copy of a model checked with a copy of the property file is compared with
the certified original).
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import hashlib
import json
import os
import platform
import re
import time
from collections.abc import Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import VerifierError
from ..fileio import OutputError, remove_stale_temporaries, same_file, signals_deferred, write_bytes_atomic, write_text_atomic
from ..formats.text import json_dumps, load_json, message_error
from ..paths import is_file, resolved, safe_filename

__all__ = [
    "FORMAT",
    "VERSION",
    "CertificateFileError",
    "VERDICT_RANK",
    "verdict_change",
    "build_certificate",
    "write_baseline",
    "baseline_lock",
    "lock_path",
    "BaselineLockedError",
    "DEFAULT_LOCK_TIMEOUT",
    "load_baseline",
    "CheckChange",
    "ModelChange",
    "Comparison",
    "compare",
    "AuditItem",
    "Audit",
    "audit",
    "recorded_spec",
    "PROOF_KINDS",
    "sha256_file",
]

FORMAT = "verifier-check-certificate"
VERSION = 1
#: Verdict order for comparisons: ``mismatch`` (the property holds, a figure differs from
#: ``expect``) ranks with ``pass``; a figure is not a verdict.
VERDICT_RANK = {"pass": 3, "mismatch": 3, "unknown": 2, "fail": 1, "error": 0}


class CertificateFileError(VerifierError):
    """A certificate file cannot be used: unreadable, not JSON, wrong format, missing fields."""


def sha256_file(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:  # in chunks: a copy a certificate names may be large
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _rel(path: str | Path, start: Path) -> str:
    return Path(os.path.relpath(resolved(path), resolved(start))).as_posix()


def _display(path: Path) -> str:
    from ..paths import display_path

    return str(display_path(path))


# -- building and writing ------------------------------------------------------------------


def build_certificate(doc: Mapping[str, Any], outcomes: Sequence[Any], cert_path: str | Path) -> dict:
    """The certificate of a run (not written; see :func:`write_baseline`).

    Parameters
    ----------
    doc : mapping
        The JSON document of ``verifier check`` (``states`` mode ``changed``
        or ``all``, so counterexamples carry their states).
    outcomes : sequence of Outcome
        The outcomes behind ``doc`` (for each check's specification and model).
    cert_path : path
        Where the certificate will live (paths are made relative to its directory).
    """
    from ..mission.setup import check_input_files

    cert_path = Path(cert_path)
    base = cert_path.parent
    props = Path(doc["properties"])
    models: dict[str, dict] = {}
    inputs: dict[str, dict] = {}
    used_copy_names: set[str] = set()
    used_input_names: set[str] = set()
    checks = []
    by_name = {c["name"]: c for c in doc["checks"]}
    for o in outcomes:
        sp = o.spec
        mkey = str(resolved(sp.model))
        if mkey not in models:
            name = Path(sp.model).name
            if name in used_copy_names:
                name = f"{len(models)}-{name}"
            used_copy_names.add(name)
            entry = {"path": _rel(sp.model, base), "copy": f"models/{name}"}
            try:
                entry["sha256"] = sha256_file(sp.model)
            except OSError:
                entry["sha256"] = None
            models[mkey] = entry
        c = dict(by_name[sp.name])
        c["model"] = models[mkey]["path"]
        files = {}
        for role, fp in check_input_files(sp).items():
            ikey = str(fp)
            if ikey not in inputs:
                name = fp.name
                if name in used_input_names:
                    name = f"{len(inputs)}-{name}"
                used_input_names.add(name)
                try:
                    sha = sha256_file(fp)
                except OSError:
                    sha = None
                inputs[ikey] = {"path": _rel(fp, base), "copy": f"inputs/{name}", "role": role, "sha256": sha}
            files[role] = inputs[ikey]["path"]
        if files:
            c["inputs"] = files
        c["spec"] = {
            "kind": sp.kind,
            "options": dict(sp.options),
            "expect": dict(sp.expect),
            "stop_early": sp.stop_early,
            "limit_states": sp.limit_states,
            "description": sp.description,
        }
        # the proof's certificate file (written in a scratch folder) is copied next to the baseline;
        # its scratch path is not recorded (baselines are deterministic)
        typed = c.get("proof") if isinstance(c.get("proof"), dict) else {}
        src = c.pop("certificate", None)
        c["proof"] = None
        if isinstance(src, str) and is_file(src):
            copy = f"proofs/{safe_filename(sp.name)}.json"
            src = _portable_proof(Path(src), base / copy, base / models[mkey]["copy"],
                                  {role: base / inputs[str(fp)]["copy"] for role, fp in check_input_files(sp).items()})
            c["proof"] = {"kind": typed.get("kind"), "source": str(src), "copy": copy, "sha256": sha256_file(src)}
        # timings are facts about the run, not about the model: a baseline records none (it is
        # deterministic: two runs give the same file but for 'created'); the HTML report has them
        c.pop("seconds", None)
        if isinstance(c.get("details"), dict):
            c["details"] = _without_timings(c["details"])
        checks.append(c)
    counts: dict[str, int] = {}
    for c in checks:
        counts[c["verdict"]] = counts.get(c["verdict"], 0) + 1
    return {
        "format": FORMAT,
        "version": VERSION,
        "created": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        "tool": {"name": "verifier", "version": __version__, "python": platform.python_version()},
        "properties": {"path": _rel(props, base), "sha256": sha256_file(props) if is_file(props) else None},
        "models": list(models.values()),
        "inputs": list(inputs.values()),
        "checks": checks,
        "proofs_note": (
            "checks decided by the SAT engine carry their proof certificate (verifier.sat.certificate "
            "format, validated by 'verifier certificate verify') under checks[].proof, and so do the passes "
            "of mission-generic checks (mission = \"any\": an explicit inductive invariant); other explicit-state "
            "checks have none (their evidence is the exhaustive search and the replayed counterexamples)"
        ),
        "summary": counts,
        "exit_code": doc.get("exit_code"),
    }


def _is_timing(key: str) -> bool:
    return key == "seconds" or key.endswith("_seconds") or key.startswith("seconds_") or key in ("phases", "built")


def _without_timings(d):
    """``d`` without its timing statistics (keys ``seconds``, ``*_seconds``, ``seconds_*``, ``phases``, ``built``)."""
    if isinstance(d, dict):
        return {k: _without_timings(v) for k, v in d.items() if not _is_timing(str(k))}
    if isinstance(d, list):
        return [_without_timings(v) for v in d]
    return d


def _portable_proof(src: Path, dst: Path, model_copy: Path, input_copies: Mapping[str, Path]) -> Path:
    """A copy of the scratch proof certificate ``src`` as it will be stored at ``dst``: deterministic and portable.

    Its model (and, for a mission proof, its policy and mission files) are
    named by paths relative to ``dst`` pointing at the baseline's copies, with
    no machine-specific ``absolute`` path; the engine's timing is dropped.  The
    recorded SHA-256 values are kept, so the checker still verifies that the
    copies are the files the proof was made for.  Written next to ``src``
    (the scratch folder); returns its path.
    """
    try:
        doc = load_json(src, "proof certificate", error=message_error(CertificateFileError))
    except CertificateFileError:
        return src  # not readable here: the audit will say so
    if not isinstance(doc, dict):
        return src
    model = doc.get("model")
    if isinstance(model, dict) and "path" in model:
        model["path"] = Path(os.path.relpath(model_copy, dst.parent)).as_posix()
        model.pop("absolute", None)
    joint = doc.get("joint")
    if isinstance(joint, dict):
        for role, copy in input_copies.items():
            entry = joint.get(role)
            if isinstance(entry, dict):
                entry["path"] = Path(os.path.relpath(copy, dst.parent)).as_posix()
                entry.pop("absolute", None)
    if isinstance(doc.get("engine"), dict):
        doc["engine"] = _without_timings(doc["engine"])
    out = src.with_name(src.stem + ".baseline.json")
    out.write_text(json_dumps(doc, indent=1) + "\n", encoding="utf-8")
    return out


#: Seconds a writer of a baseline waits for another one to finish (``verifier certify --lock-timeout``).
DEFAULT_LOCK_TIMEOUT = 300.0

#: The baseline locks this process holds (lock path -> depth), so :func:`write_baseline` can be
#: called by a caller that already holds the lock (``verifier certify --write``).
_HELD: dict[str, int] = {}


class BaselineLockedError(CertificateFileError):
    """Another writer holds the lock of a baseline for longer than the lock timeout."""


def lock_path(cert_path: str | Path) -> Path:
    """The lock file of the baseline ``cert_path``: ``.NAME.lock`` next to it."""
    cert_path = Path(cert_path)
    return cert_path.parent / f".{cert_path.name}.lock"


def _journal_path(cert_path: Path) -> Path:
    return cert_path.parent / f".{cert_path.name}.pending"


@contextmanager
def baseline_lock(cert_path: str | Path, *, timeout: float = DEFAULT_LOCK_TIMEOUT, on_wait=None):
    """Hold the writer's lock of a baseline (an exclusive ``flock`` on ``.NAME.lock`` next to it).

    Two writers of one baseline run one after the other: the second waits up
    to ``timeout`` seconds, then fails.  The lock file is removed on release;
    a waiter that then holds a lock on the removed file sees that the path
    names another file (or none) and tries again, so two writers never both
    hold "the" lock.  A writer killed with the lock held releases it (the
    kernel drops ``flock`` locks with the process); its lock file stays
    behind and is reused, and what it left half done (see
    :func:`write_baseline`) is cleared as soon as the next writer holds the
    lock.  Reentrant within one process.

    Parameters
    ----------
    cert_path : path
        The certificate (its folder must exist).
    timeout : float
        Seconds to wait for another writer (0: try once).
    on_wait : callable, optional
        Called once with the lock path and the holder's pid (or None) when
        the lock is busy.

    Raises
    ------
    BaselineLockedError
        The lock is still held after ``timeout`` seconds.
    OutputError
        The lock file cannot be created.
    """
    lock = lock_path(cert_path)
    key = os.path.realpath(lock)
    if key in _HELD:
        _HELD[key] += 1
        try:
            yield lock
        finally:
            _HELD[key] -= 1
        return
    deadline = time.monotonic() + max(0.0, timeout)
    told = False
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666)
        except OSError as exc:
            raise OutputError(f"{lock}: cannot create the lock file of {cert_path}: {exc.strerror or exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            if time.monotonic() >= deadline:
                who = f" (pid {holder})" if holder else ""
                raise BaselineLockedError(
                    f"{cert_path}: another writer{who} holds its lock {lock}; gave up after {timeout:g} s "
                    "(wait longer with --lock-timeout SECONDS)") from None
            if not told and on_wait is not None:
                on_wait(lock, holder)
            told = True
            time.sleep(min(0.05, max(0.0, deadline - time.monotonic())))
            continue
        except BaseException:
            os.close(fd)
            raise
        try:  # the holder we waited for may have removed the file: then lock the file that is there now
            a, b = os.fstat(fd), os.stat(lock)
            same = (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
    except OSError:
        pass
    _HELD[key] = 1
    try:
        _recover(Path(cert_path))
        yield lock
    finally:
        with signals_deferred():  # a Ctrl-C now would leave the lock file behind
            del _HELD[key]
            try:
                os.unlink(lock)
            except OSError:
                pass
            os.close(fd)  # releases the lock


def _holder(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
        return int(text) if text.isdigit() else None
    except (OSError, ValueError):
        return None


def _content_name(folder: str, name: str, sha: str) -> str:
    """``folder/STEM.<12 hex of sha>SUFFIX``: a copy's name depends on its content only."""
    p = Path(name)
    stem = re.sub(r"\.[0-9a-f]{12}$", "", p.stem)  # a name that is already content-addressed
    return f"{folder}/{stem}.{sha[:12]}{p.suffix}"


def _references(cert: Any) -> set[str]:
    """The files (relative paths) a certificate document refers to: copies and proof copies."""
    refs: set[str] = set()
    if not isinstance(cert, dict):
        return refs
    for key in ("models", "inputs"):
        for m in cert.get(key) or []:
            if isinstance(m, dict) and isinstance(m.get("copy"), str):
                refs.add(m["copy"])
    for c in cert.get("checks") or []:
        p = c.get("proof") if isinstance(c, dict) else None
        if isinstance(p, dict) and isinstance(p.get("copy"), str):
            refs.add(p["copy"])
    return refs


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _inside(base: Path, rel: str) -> Path | None:
    """``base / rel`` when ``rel`` is a relative path that stays inside ``base``, else None."""
    p = Path(rel)
    if p.is_absolute() or ".." in p.parts or not p.parts:
        return None
    return base / p


def _shared(cert_path: Path) -> set[str]:
    """Files other baselines in the same folder use: the references of every other certificate
    there, and the files their writers' journals list (a folder may hold several baselines)."""
    base = cert_path.parent
    out: set[str] = set()
    try:
        entries = [e for e in os.scandir(base) if e.is_file(follow_symlinks=False)]
    except OSError:
        return out
    for e in entries:
        path = Path(e.path)
        if path.name in (cert_path.name, _journal_path(cert_path).name):
            continue
        if path.name.startswith(".") and path.name.endswith(".pending"):
            doc = _read_json(path)
            if isinstance(doc, dict):
                out.update(r for k in ("new", "old") for r in doc.get(k, []) if isinstance(r, str))
        elif path.suffix == ".json" and e.stat().st_size < 64 << 20:
            doc = _read_json(path)
            if isinstance(doc, dict) and doc.get("format") == FORMAT:
                out |= _references(doc)
    return out


def _remove_unreferenced(cert_path: Path, candidates, keep: set[str], protect) -> None:
    """Remove the files ``candidates`` (relative to the baseline's folder) not in ``keep``, not an
    input (``protect``) and not used by another baseline in the same folder."""
    base = cert_path.parent
    doomed = sorted(set(candidates) - keep)
    if doomed:
        doomed = [r for r in doomed if r not in _shared(cert_path)]
    for rel in doomed:
        p = _inside(base, rel)
        if p is None or not p.is_file() or p.is_symlink() or any(same_file(p, q) for q in protect):
            continue
        try:
            p.unlink()
        except OSError:
            pass
    for folder in ("models", "inputs", "proofs"):
        try:
            (base / folder).rmdir()  # only when empty
        except OSError:
            pass


def _recover(cert_path: Path) -> None:
    """Finish what a killed writer left: files of its journal the certificate does not refer to, temporaries."""
    base = cert_path.parent
    journal = _journal_path(cert_path)
    pending = _read_json(journal)
    if journal.exists():
        current = _read_json(cert_path)
        keep = _references(current)
        protect = []  # never remove a file the certificate records as an input (a copy that is its own original)
        if isinstance(current, dict):
            protect = [base / str(m.get("path")) for k in ("models", "inputs") for m in current.get(k) or [] if isinstance(m, dict)]
        if isinstance(pending, dict):
            listed = [r for k in ("new", "old") for r in pending.get(k, []) if isinstance(r, str)]
            _remove_unreferenced(cert_path, listed, keep, protect)
        try:
            journal.unlink()
        except OSError:
            pass
    for folder in (base, base / "models", base / "inputs", base / "proofs"):
        remove_stale_temporaries(folder)


def write_baseline(cert: dict, cert_path: str | Path, *, lock_timeout: float = DEFAULT_LOCK_TIMEOUT, on_wait=None,
                   report: str | None = None) -> Path:
    """Write ``cert`` and copy its models, inputs and proof certificates next to it, as one unit.

    The copies are taken from the paths recorded in ``cert`` (relative to the
    certificate's directory) and must still have the recorded hashes.

    Design note
    -----------
    A baseline is several files, and a kill at any moment must leave either
    the old baseline or the new one, both auditable.  The certificate is the
    only entry point (every other file is reached through it), so it is the
    switch:

    1. under the baseline's lock (:func:`baseline_lock`), finish what a
       killed writer left (its journal, its temporary files);
    2. record in a journal (``.NAME.pending``) the files about to be
       created and the old ones about to be dropped;
    3. write every copy under a *content-addressed* name
       (``models/auv.<12 hex of its SHA-256>.wmod``, ``inputs/...``,
       ``proofs/<check>.<hex>.json``), each atomically; a file the old
       certificate uses is never touched (a same name means the same bytes);
    4. replace the certificate atomically: the switch;
    5. write the HTML report (``index.html``, if given), remove the files
       only the old certificate used, then the journal.

    Killed before 4, the old certificate and all its files are intact (the
    new files are unreferenced, removed by the next writer or, on an
    exception or Ctrl-C, at once); killed after 4, the new certificate
    and all its files are complete.  Ctrl-C and SIGTERM are held back from
    just before 4 to the end of 5 (:func:`verifier.fileio.signals_deferred`),
    so they leave the old baseline or the complete new one, report and
    clean-up included; only SIGKILL can leave the old ``index.html`` (a
    report, not evidence: the audit does not read it) or unreferenced files
    for the next writer to remove.  Names depend on content only, so
    committed baselines are deterministic.

    Parameters
    ----------
    cert : dict
        From :func:`build_certificate` (its ``copy`` and ``proof`` entries are
        rewritten to the names written).
    cert_path : path
    lock_timeout : float
        Seconds to wait for another writer of this baseline.
    on_wait : callable, optional
        See :func:`baseline_lock`.
    report : str, optional
        The HTML report of the run, written as ``index.html`` next to the
        certificate right after the switch.

    Raises
    ------
    CertificateFileError
        An input changed while it was being certified, or cannot be read.
    BaselineLockedError
    OutputError
        A file cannot be written.
    """
    cert_path = Path(cert_path)
    base = cert_path.parent
    try:
        base.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{base}: cannot create the baseline folder: {exc.strerror or exc}") from None
    with baseline_lock(cert_path, timeout=lock_timeout, on_wait=on_wait):
        protect = [base / m["path"] for m in list(cert["models"]) + list(cert.get("inputs", []))]
        old_refs = _references(_read_json(cert_path))
        planned: dict[str, bytes] = {}
        for m in list(cert["models"]) + list(cert.get("inputs", [])):
            src = base / m["path"]
            try:
                data = src.read_bytes()
            except OSError as exc:
                raise CertificateFileError(f"{src}: cannot read it to copy it into the baseline: {exc.strerror or exc}") from None
            sha = hashlib.sha256(data).hexdigest()
            if m.get("sha256") and sha != m["sha256"]:
                raise CertificateFileError(f"{src}: changed while it was being certified")
            m["sha256"] = sha
            m["copy"] = _content_name(Path(m["copy"]).parent.as_posix(), Path(m["copy"]).name, sha)
            planned[m["copy"]] = data
        copies = {m["path"]: base / m["copy"] for m in cert["models"]}
        input_copies = {m["path"]: base / m["copy"] for m in cert.get("inputs", [])}
        for c in cert["checks"]:
            p = c.get("proof")
            if not p:
                continue
            src = Path(p["source"]) if p.get("source") else base / p["copy"]
            folder = Path(p["copy"]).parent.as_posix()
            roles = {role: input_copies[path] for role, path in (c.get("inputs") or {}).items() if path in input_copies}
            data = _proof_bytes(src, base / folder, copies.get(c["model"]), roles)
            sha = hashlib.sha256(data).hexdigest()
            rel = _content_name(folder, Path(p["copy"]).name, sha)
            planned[rel] = data
            c["proof"] = {"kind": p.get("kind"), "copy": rel, "sha256": sha}
        text = json_dumps(cert, indent=1) + "\n"
        new_refs = set(planned)
        journal = _journal_path(cert_path)
        try:
            write_text_atomic(journal, json_dumps({"new": sorted(new_refs - old_refs), "old": sorted(old_refs - new_refs)}, indent=1) + "\n")
            for rel, data in planned.items():
                dst = base / rel
                if dst.is_file() and not dst.is_symlink() and sha256_file(dst) == hashlib.sha256(data).hexdigest():
                    continue  # already there, byte for byte (content-addressed: the old baseline's copy)
                write_bytes_atomic(dst, data, make_parents=True)
            with signals_deferred():
                write_text_atomic(cert_path, text)  # the switch
                try:
                    if report is not None:
                        write_text_atomic(base / "index.html", report)
                finally:
                    _remove_unreferenced(cert_path, old_refs - new_refs, new_refs, protect)
                    try:
                        journal.unlink()
                    except OSError:
                        pass
        except BaseException:
            if not _is(cert_path, text):
                # not switched: the old baseline stands; drop what this run added
                _remove_unreferenced(cert_path, new_refs - old_refs, old_refs, protect)
            # switched or not (an unchanged baseline holds the same text before the switch), the
            # clean-up is done: the journal goes either way
            try:
                journal.unlink()
            except OSError:
                pass
            raise
    return cert_path


def _is(path: Path, text: str) -> bool:
    """Whether ``path`` holds ``text`` (after an exception: did the switch happen?)."""
    try:
        return path.read_text(encoding="utf-8") == text
    except (OSError, ValueError):
        return False


def _proof_bytes(src: Path, dst_dir: Path, model_copy: Path | None, input_copies: Mapping[str, Path] | None = None) -> bytes:
    """A proof certificate's copy, its model (and a mission proof's policy and mission) pointing at the
    certified copies (paths relative to ``dst_dir``, no machine-specific ``absolute`` path).

    The proof's recorded SHA-256 of the model is kept, so the checker still
    verifies that the copy is the model the proof was made for.
    """
    doc = load_json(src, "proof certificate", error=message_error(CertificateFileError))
    model = doc.get("model") if isinstance(doc, dict) else None
    if model_copy is not None and isinstance(model, dict) and "path" in model:
        model["path"] = Path(os.path.relpath(model_copy, dst_dir)).as_posix()
        model.pop("absolute", None)
    for entry in (doc.get("joint") or {}).values() if isinstance(doc.get("joint"), dict) else ():
        if isinstance(entry, dict):
            entry.pop("absolute", None)  # machine-specific; the baseline's copies are named relatively
    joint = doc.get("joint") if isinstance(doc, dict) else None
    if isinstance(joint, dict):
        for role, copy in (input_copies or {}).items():
            entry = joint.get(role)
            if isinstance(entry, dict) and "path" in entry:
                entry["path"] = Path(os.path.relpath(copy, dst_dir)).as_posix()
    return (json_dumps(doc, indent=1) + "\n").encode("utf-8")


def load_baseline(path: str | Path) -> dict:
    """Read and shape-check a certificate file: every field the tool reads has its type.

    A baseline of no check certifies nothing and is refused too.

    Raises
    ------
    CertificateFileError
        Unreadable, not JSON, another format or version, a field missing or of
        the wrong type (the message names the check or entry and the field).
    """
    path = Path(path)
    cert = load_json(path, "certificate", error=message_error(CertificateFileError))
    if not isinstance(cert, dict) or cert.get("format") != FORMAT:
        raise CertificateFileError(f"{path}: not a {FORMAT} file")
    if cert.get("version") != VERSION:
        raise CertificateFileError(f"{path}: unsupported certificate version {str(cert.get('version'))[:40]!r}")
    _shape_check(cert, path)
    return cert


_HEX64 = frozenset("0123456789abcdef")


def _type_name(v) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "a list", dict: "an object",
            type(None): "null"}.get(type(v), type(v).__name__)


def _shape_check(cert: dict, path: Path) -> None:
    """Raise :class:`CertificateFileError` at the first field of ``cert`` without its type."""
    from ..formats.properties import KINDS

    def bad(where: str, key: str, want: str, v) -> CertificateFileError:
        return CertificateFileError(f"{path}: {where}: '{key}' must be {want}, not {_type_name(v)}"
                                    + (f" ({v!r})" if not isinstance(v, (dict, list)) else ""))

    def need(d: dict, where: str, key: str, ok, want: str, *, optional: bool = False):
        if key not in d:
            if optional:
                return None
            raise CertificateFileError(f"{path}: {where}: missing '{key}'")
        v = d[key]
        if not ok(v):
            raise bad(where, key, want, v)
        return v

    is_str = lambda v: isinstance(v, str)  # noqa: E731
    is_int = lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0  # noqa: E731
    is_num = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)  # noqa: E731
    is_sha = lambda v: isinstance(v, str) and len(v) == 64 and set(v) <= _HEX64  # noqa: E731
    opt = lambda f: (lambda v: v is None or f(v))  # noqa: E731

    def is_copy(v) -> bool:  # a path inside the certificate's folder
        return isinstance(v, str) and bool(v) and not Path(v).is_absolute() and ".." not in Path(v).parts

    need(cert, "certificate", "created", is_str, "a string", optional=True)
    tool = need(cert, "certificate", "tool", lambda v: isinstance(v, dict), "an object")
    need(tool, "'tool'", "version", is_str, "a string", optional=True)
    props = need(cert, "certificate", "properties", lambda v: isinstance(v, dict), "an object")
    need(props, "'properties'", "path", is_str, "a string")
    need(props, "'properties'", "sha256", opt(is_sha), "a SHA-256 (64 hex digits) or null")
    paths = {}
    for section, what in (("models", "model"), ("inputs", "input")):
        entries = need(cert, "certificate", section, lambda v: isinstance(v, list), "a list", optional=section == "inputs")
        for i, m in enumerate(entries or []):
            where = f"{what} entry {i + 1}"
            if not isinstance(m, dict):
                raise CertificateFileError(f"{path}: {where} must be an object, not {_type_name(m)}")
            p = need(m, where, "path", is_str, "a string")
            need(m, f"{what} {p}", "copy", is_copy, "a relative path inside the certificate's folder")
            need(m, f"{what} {p}", "sha256", is_sha, "a SHA-256 (64 hex digits)")
            if section == "inputs":
                need(m, f"input {p}", "role", is_str, "a string", optional=True)
            paths.setdefault(section, set()).add(p)
    checks = need(cert, "certificate", "checks", lambda v: isinstance(v, list), "a list")
    if not checks:
        raise CertificateFileError(f"{path}: the certificate has no checks: it certifies nothing")
    seen = set()
    for i, c in enumerate(checks):
        if not isinstance(c, dict):
            raise CertificateFileError(f"{path}: check entry {i + 1} must be an object, not {_type_name(c)}")
        name = need(c, f"check entry {i + 1}", "name", lambda v: isinstance(v, str) and v, "a non-empty string")
        where = f"check '{name}'"
        if name in seen:
            raise CertificateFileError(f"{path}: {where} appears twice")
        seen.add(name)
        kind = need(c, where, "kind", lambda v: isinstance(v, str) and v in KINDS, f"one of the check kinds ({', '.join(KINDS)})")
        need(c, where, "verdict", lambda v: isinstance(v, str) and v in VERDICT_RANK, f"one of {', '.join(VERDICT_RANK)}")
        model = need(c, where, "model", is_str, "a string (the path of one of the certificate's models)")
        if model not in paths.get("models", set()):
            raise CertificateFileError(f"{path}: {where}: its model {model!r} is not one of the certificate's models")
        for key in ("states", "transitions"):
            need(c, where, key, is_int, "a non-negative integer")
        need(c, where, "counted", lambda v: isinstance(v, bool), "a boolean", optional=True)
        need(c, where, "seconds", is_num, "a number", optional=True)
        for key in ("reason", "error", "mismatch", "engine", "method", "delegated"):
            need(c, where, key, opt(is_str), "a string or null", optional=True)
        need(c, where, "depth", opt(is_int), "a non-negative integer or null", optional=True)
        need(c, where, "details", lambda v: isinstance(v, dict), "an object", optional=True)
        cex = need(c, where, "counterexample", opt(lambda v: isinstance(v, dict)), "an object or null", optional=True)
        if cex is not None:
            need(cex, f"{where}, counterexample", "kind", is_str, "a string")
            need(cex, f"{where}, counterexample", "steps", lambda v: isinstance(v, list) and all(isinstance(x, dict) for x in v),
                 "a list of objects")
            need(cex, f"{where}, counterexample", "initial", lambda v: isinstance(v, dict), "an object", optional=True)
        proof = need(c, where, "proof", opt(lambda v: isinstance(v, dict)), "an object or null", optional=True)
        if proof is not None:
            need(proof, f"{where}, proof", "kind", opt(is_str), "a string or null", optional=True)
            need(proof, f"{where}, proof", "copy", is_copy, "a relative path inside the certificate's folder")
            need(proof, f"{where}, proof", "sha256", is_sha, "a SHA-256 (64 hex digits)")
        files = need(c, where, "inputs", lambda v: isinstance(v, dict) and all(isinstance(x, str) for x in v.values()),
                     "an object of file paths", optional=True)
        for role, rel in (files or {}).items():
            if rel not in paths.get("inputs", set()):
                raise CertificateFileError(f"{path}: {where}: its {role} {rel!r} is not one of the certificate's inputs")
        spec = need(c, where, "spec", lambda v: isinstance(v, dict), "an object", optional=True)
        if spec is not None:
            sw = f"{where}, spec"
            need(spec, sw, "kind", lambda v: v == kind, f"the check's kind {kind!r}")
            need(spec, sw, "options", lambda v: isinstance(v, dict), "an object")
            need(spec, sw, "expect", lambda v: isinstance(v, dict) and all(is_int(x) for x in v.values()),
                 "an object of non-negative integers", optional=True)
            need(spec, sw, "stop_early", lambda v: isinstance(v, bool), "a boolean", optional=True)
            need(spec, sw, "limit_states", opt(lambda v: is_int(v) and v > 0), "a positive integer or null", optional=True)
            need(spec, sw, "description", opt(is_str), "a string", optional=True)
    need(cert, "certificate", "exit_code", opt(lambda v: v in (0, 1, 2, 3, 4)), "an exit code (0 to 4)", optional=True)


# -- comparison -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CheckChange:
    """One check compared with the baseline.

    Attributes
    ----------
    status : str
        The verdict comparison: ``same``, ``better``, ``worse``, ``undecided``
        (a bound left the check ``unknown`` where the baseline had a verdict),
        ``new`` or ``removed``.
    figures : str
        The figures that changed, as text (empty: none).
    figures_changed : dict
        ``{"states": {"old": 10, "new": 12}, ...}``: the figures that changed,
        compared only when both runs enumerated the state space.  A category
        of its own, never a verdict change.
    """

    name: str
    old: str | None
    new: str | None
    status: str
    figures: str = ""
    message: str = ""
    figures_changed: Mapping[str, Mapping[str, int]] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "old": self.old, "new": self.new, "status": self.status, "figures": self.figures,
                "figures_changed": {k: dict(v) for k, v in self.figures_changed.items()}, "message": self.message}


@dataclass(frozen=True)
class ModelChange:
    """One model compared with its certified copy (``diff`` None: byte-identical, or no baseline copy)."""

    path: str
    baseline_copy: str | None
    identical: bool
    diff: Any = None  # verifier.explicit.diff.ModelDiff
    note: str = ""
    #: ``model`` (a model file's closed loop) or ``joint`` (a mission setup's joint system)
    kind: str = "model"
    #: for printing witnesses: (old automata, new automata) of the compared systems
    loops: Any = field(default=None, compare=False, repr=False)

    @property
    def behaviour_changed(self) -> bool:
        """A witness string shows a difference (found within the bounds: a real change)."""
        return bool(self.diff is not None and self.diff.behaviour_changed)

    @property
    def undecided(self) -> bool:
        """A bound stopped the diff before it found any difference: the behaviour may or may not have changed."""
        return bool(self.diff is not None and not self.diff.complete and not self.diff.behaviour_changed)

    def to_json(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "path": self.path,
            "baseline_copy": self.baseline_copy,
            "identical": self.identical,
            "behaviour_changed": self.behaviour_changed,
            "undecided": self.undecided,
            "note": self.note,
            "diff": None if self.diff is None else self.diff.to_json(),
        }


@dataclass(frozen=True)
class Comparison:
    """The outcome of :func:`compare`."""

    checks: tuple[CheckChange, ...]
    models: tuple[ModelChange, ...]
    accept: bool = False
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def regressions(self) -> tuple[CheckChange, ...]:
        return tuple(c for c in self.checks if c.status == "worse")

    @property
    def removed(self) -> tuple[CheckChange, ...]:
        return tuple(c for c in self.checks if c.status == "removed")

    @property
    def behaviour_changes(self) -> tuple[ModelChange, ...]:
        return tuple(m for m in self.models if m.behaviour_changed)

    @property
    def figure_changes(self) -> tuple[CheckChange, ...]:
        """Checks whose figures changed (reported, never a regression)."""
        return tuple(c for c in self.checks if c.figures_changed)

    @property
    def undecided(self) -> tuple[CheckChange | ModelChange, ...]:
        """What a bound left open: checks now ``unknown``, behaviour diffs stopped before any witness.

        An undecided diff is accepted by ``accept`` (as any behaviour change
        is); an undecided check is not.
        """
        checks = tuple(c for c in self.checks if c.status == "undecided")
        return checks + (() if self.accept else tuple(m for m in self.models if m.undecided))

    @property
    def certified(self) -> bool:
        if self.regressions or self.undecided:
            return False
        return self.accept or not (self.removed or self.behaviour_changes)

    @property
    def exit_code(self) -> int:
        """0 certified; 1 a regression, or an unaccepted removal or behaviour change; 3 undecided (a bound)."""
        if self.regressions or (not self.accept and (self.removed or self.behaviour_changes)):
            return 1
        return 3 if self.undecided else 0

    @property
    def reasons(self) -> list[str]:
        out = []
        for c in self.regressions:
            out.append(f"check '{c.name}' got worse: {c.old} -> {c.new}")
        if not self.accept:
            for c in self.removed:
                out.append(f"check '{c.name}' is gone (use --accept if intended)")
            for m in self.behaviour_changes:
                what = "the behaviour" if m.kind == "joint" else "the closed-loop behaviour"
                out.append(f"{what} of {m.diff.new} changed (use --accept if intended): {m.diff.summary}")
        for u in self.undecided:
            if isinstance(u, CheckChange):
                out.append(f"check '{u.name}' is undecided: {u.old} -> unknown ({u.message or 'a limit stopped it'})")
            else:
                out.append(f"the behaviour diff of {u.diff.new} is undecided: {u.diff.reason or 'a limit stopped it'}")
        return out

    def to_json(self) -> dict[str, Any]:
        return {
            "certified": self.certified,
            "exit_code": self.exit_code,
            "accept": self.accept,
            "reasons": self.reasons,
            "figures_changed": {c.name: {k: dict(v) for k, v in c.figures_changed.items()} for c in self.figure_changes},
            "checks": [c.to_json() for c in self.checks],
            "models": [m.to_json() for m in self.models],
            "notes": list(self.notes),
        }


def verdict_change(old: str, new: str) -> str:
    """``same``, ``better``, ``worse`` or ``undecided`` (a bound left ``new`` unknown; ``old`` was a verdict)."""
    if new == "unknown" and old != "unknown":
        return "undecided"
    ro, rn = VERDICT_RANK[old], VERDICT_RANK[new]
    return "same" if ro == rn else ("better" if rn > ro else "worse")


def _counted(c: Mapping[str, Any]) -> bool:
    """Whether a check entry's figures are the exact reachable figures (older baselines: an explicit, decided run)."""
    if "counted" in c:
        return bool(c["counted"])
    return c.get("engine", "explicit") == "explicit" and c.get("verdict") in ("pass", "fail", "mismatch")


def _figure_changes(old: Mapping[str, Any], new: Mapping[str, Any]) -> dict[str, dict[str, int]]:
    """The figures that differ, when both entries enumerated the state space (else none are compared)."""
    if not (_counted(old) and _counted(new)):
        return {}
    return {k: {"old": old.get(k, 0), "new": new.get(k, 0)} for k in ("states", "transitions")
            if old.get(k, 0) != new.get(k, 0)}


def _pair_models(baseline: dict, current: dict) -> list[tuple[dict | None, dict]]:
    old = list(baseline["models"])
    pairs: list[tuple[dict | None, dict]] = []
    rest = []
    for m in current["models"]:
        hit = next((o for o in old if o["path"] == m["path"]), None)
        if hit is not None:
            old.remove(hit)
            pairs.append((hit, m))
        else:
            rest.append(m)
    rest2 = []
    for m in rest:
        hit = next((o for o in old if Path(o["path"]).name == Path(m["path"]).name), None)
        if hit is not None:
            old.remove(hit)
            pairs.append((hit, m))
        else:
            rest2.append(m)
    if len(rest2) == 1 and len(old) == 1:
        pairs.append((old.pop(), rest2.pop()))
    pairs += [(None, m) for m in rest2]
    return pairs


def compare(
    baseline: dict,
    baseline_path: str | Path,
    current: dict,
    current_path: str | Path,
    *,
    accept: bool = False,
    limits=None,
    progress=None,
) -> Comparison:
    """Compare a run (``current``, a :func:`build_certificate` dict) with a baseline certificate.

    Parameters
    ----------
    baseline : dict
        :func:`load_baseline` of ``baseline_path``.
    baseline_path, current_path : path
        The certificate files (relative paths inside them are resolved from
        their directories; ``current_path`` is usually the same file).
    accept : bool
        Accept removed checks and behaviour changes.
    limits, progress :
        Passed to :func:`verifier.explicit.diff.diff_models`.
    """
    from ..explicit.diff import diff_models
    from ..formats.refs import load_model_ref
    from ..resources import NO_LIMITS

    bdir, cdir = Path(baseline_path).parent, Path(current_path).parent
    old = {c["name"]: c for c in baseline["checks"]}
    new = {c["name"]: c for c in current["checks"]}
    checks = []
    for name, c in new.items():
        o = old.get(name)
        if o is None:
            checks.append(CheckChange(name, None, c["verdict"], "new"))
            continue
        from .outcome import check_message

        figs = _figure_changes(o, c)
        text = "; ".join(f"{k} {v['old']:,} -> {v['new']:,}" for k, v in figs.items())
        msg = check_message(c) if c["verdict"] != "pass" else ""
        checks.append(CheckChange(name, o["verdict"], c["verdict"], verdict_change(o["verdict"], c["verdict"]), text,
                                  msg, figs))
    for name, o in old.items():
        if name not in new:
            checks.append(CheckChange(name, o["verdict"], None, "removed"))
    models, notes = [], []
    for bm, cm in _pair_models(baseline, current):
        cur_file = cdir / cm["path"]
        if bm is None:
            models.append(ModelChange(cm["path"], None, False, None, "not in the baseline (new model file)"))
            continue
        copy = _verified_copy(bdir, bm, baseline_path)
        note = "" if bm["path"] == cm["path"] else f"compared with the baseline's {bm['path']}"
        if cm.get("sha256") == bm["sha256"]:
            models.append(ModelChange(cm["path"], bm["copy"], True, None, note))
            continue
        d = diff_models(
            load_model_ref(copy),
            load_model_ref(cur_file),
            limits=limits or NO_LIMITS,
            progress=progress,
            old_label=f"the certified copy ({bm['copy']} next to the certificate)",
            new_label=_display(cur_file),
        )
        models.append(ModelChange(cm["path"], bm["copy"], False, d, note))
    models.extend(_joint_changes(baseline, bdir, current, cdir, limits or NO_LIMITS, progress))
    for bi in baseline.get("inputs", []):
        ci = next((i for i in current.get("inputs", []) if i["path"] == bi["path"]), None)
        if ci is not None and ci["sha256"] != bi["sha256"]:
            notes.append(f"input {_display(cdir / bi['path'])} ({bi.get('role', 'file')}) changed since the baseline")
    if baseline.get("tool", {}).get("version") != __version__:
        notes.append(f"baseline made by verifier {baseline.get('tool', {}).get('version')}, this is {__version__}")
    if baseline.get("properties", {}).get("sha256") != current.get("properties", {}).get("sha256"):
        notes.append("the property file changed since the baseline")
    return Comparison(tuple(checks), tuple(models), accept, tuple(notes))


def _verified_copy(base: Path, entry: Mapping[str, Any], what) -> Path:
    """The certified copy of ``entry`` (a model or input of a certificate in ``base``), its hash checked."""
    copy = base / entry["copy"]
    if not is_file(copy):
        raise CertificateFileError(f"{what}: the certified copy {entry['copy']} is missing")
    if sha256_file(copy) != entry["sha256"]:
        raise CertificateFileError(f"{what}: the certified copy {entry['copy']} does not have its recorded SHA-256")
    return copy


#: Check options that change a mission setup (besides the model, policy and mission files).
SETUP_OPTIONS = ("order", "supervisors", "plants", "specs")


def _setup_of(cert: dict, cdir: Path, c: Mapping[str, Any], *, copies: bool, what: str):
    """``(model, policy, mission)`` paths, their hashes and the setup options of mission check ``c``.

    ``copies``: the certified copies (hashes verified) instead of the recorded paths.
    None when ``c`` is not a mission check with recorded inputs.
    """
    files = c.get("inputs") or {}
    if "policy" not in files or "mission" not in files:
        return None
    ins = {i["path"]: i for i in cert.get("inputs", [])}
    mods = {m["path"]: m for m in cert["models"]}
    entries = [mods.get(c["model"]), ins.get(files["policy"]), ins.get(files["mission"])]
    if any(e is None for e in entries):
        raise CertificateFileError(f"{what}: check '{c['name']}' names an input that is not recorded")
    paths = tuple(_verified_copy(cdir, e, what) if copies else cdir / e["path"] for e in entries)
    opts = (c.get("spec") or {}).get("options", {})
    setup_opts = tuple((k, json_dumps(opts.get(k), sort_keys=True)) for k in SETUP_OPTIONS)
    return paths, tuple(e["sha256"] for e in entries), setup_opts, tuple(_display(p) for p in paths)


def _joint_changes(baseline, bdir: Path, current, cdir: Path, limits, progress) -> list[ModelChange]:
    """The joint systems (plants || supervisors || manager) of the mission checks, compared pairwise by check name."""
    old = {c["name"]: c for c in baseline["checks"]}
    seen = set()
    out = []
    for c in current["checks"]:
        o = old.get(c["name"])
        if o is None:
            continue
        new_side = _setup_of(current, cdir, c, copies=False, what="this run")
        old_side = _setup_of(baseline, bdir, o, copies=True, what="the baseline")
        if new_side is None or old_side is None:
            continue
        key = (old_side[0], new_side[0], old_side[2], new_side[2])
        if key in seen:
            continue
        seen.add(key)
        label = f"the joint system of {new_side[3][1]} on {new_side[3][2]}"
        copies = ", ".join(old_side[3])
        if old_side[1] == new_side[1] and old_side[2] == new_side[2]:
            out.append(ModelChange(label, copies, True, None, "", kind="joint"))
            continue
        from ..mission.diff import JointSide, diff_joint

        opts_old = {k: json.loads(v) for k, v in old_side[2] if v != "null"}
        opts_new = {k: json.loads(v) for k, v in new_side[2] if v != "null"}
        d, ao, an = diff_joint(
            JointSide(*old_side[0], opts_old, f"the certified copies ({copies})"),
            JointSide(*new_side[0], opts_new, label),
            limits=limits, progress=progress,
        )
        changed = [r for r, a, b in zip(("model", "policy", "mission"), old_side[1], new_side[1]) if a != b]
        if old_side[2] != new_side[2]:
            changed.append("setup options")
        out.append(ModelChange(label, copies, False, d, "changed: " + ", ".join(changed), kind="joint", loops=(ao, an)))
    return out


# -- audit ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AuditItem:
    """One obligation of an audit: ``status`` ok | failed | undecided | skipped | note.

    ``undecided``: a claim no independent search could settle within the audit's bounds
    (a livelock too big for the reference checker that the settlement did not decide)."""

    name: str
    status: str
    message: str = ""

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "status": self.status, "message": self.message}


@dataclass(frozen=True)
class Audit:
    """The outcome of :func:`audit`, three-valued: ``failed`` (some item failed),
    ``undecided`` (none failed, a bound left some open) or ``valid`` (neither)."""

    file: str
    items: tuple[AuditItem, ...]

    @property
    def failed(self) -> bool:
        """Some obligation failed: the certificate is invalid."""
        return any(i.status == "failed" for i in self.items)

    @property
    def undecided(self) -> bool:
        """No obligation failed but some is neither met nor failed (a bound left it open)."""
        return not self.failed and any(i.status == "undecided" for i in self.items)

    @property
    def valid(self) -> bool:
        """Every obligation met (or skipped with a reason): neither failed nor undecided."""
        return not self.failed and not self.undecided

    def to_json(self) -> dict[str, Any]:
        counts: dict[str, int] = {}
        for i in self.items:
            counts[i.status] = counts.get(i.status, 0) + 1
        return {"file": self.file, "valid": self.valid, "failed": self.failed, "undecided": self.undecided,
                "counts": counts,
                "items": [i.to_json() for i in self.items]}


def _counterexample_from_json(cex: Mapping[str, Any]):
    """Rebuild a :class:`~verifier.result.Counterexample` from its JSON (states: changed or all)."""
    from ..result import counterexample_from_json

    try:
        return counterexample_from_json(dict(cex))
    except ValueError as exc:
        raise CertificateFileError(str(exc)) from None


def _check_params(c: Mapping[str, Any]):
    """The module parameters a check's model was compiled with (``spec.options.params``), or None."""
    from ..formats.wmod_compile import parse_params

    raw = ((c.get("spec") or {}).get("options") or {}).get("params")
    if not raw:
        return None
    if not isinstance(raw, Mapping):
        raise CertificateFileError(f"check {c.get('name')}: spec.options.params must be a table, not {_type_name(raw)}")
    try:
        return parse_params(f"{k}={v}" for k, v in raw.items())
    except VerifierError as exc:
        raise CertificateFileError(f"check {c.get('name')}: spec.options.params: {exc}") from None


def _replay_item(c: Mapping[str, Any], model, limits=None) -> AuditItem:
    """A recorded counterexample judged as a check run judges it (:func:`verifier.checks.runners.confirm_claim`).

    The trace is replayed on the certified model (compiled with the check's module
    parameters); a livelock too big for the reference checker is settled by a search
    other than the engine that made the claim (the record's ``engine`` and ``delegated``),
    within ``limits``.  What no search settles is ``undecided``, never ``ok``."""
    from ..model.predicate import bind
    from .runners import claimant_of, confirm_claim

    name = f"counterexample {c['name']}"
    cex = c["counterexample"]
    try:
        ce = _counterexample_from_json(cex)
    except (CertificateFileError, KeyError, TypeError, IndexError) as exc:
        return AuditItem(name, "failed", f"malformed counterexample: {exc}")
    if isinstance(model, VerifierError):
        return AuditItem(name, "failed", f"the certified model cannot be compiled with the check's parameters: {model}")
    by = {a.name: a for a in model.components}
    missing = [n for n in ce.trace.components if n not in by]
    if missing:
        return AuditItem(name, "skipped", f"components not in the model file (synthesised): {', '.join(missing[:4])}")
    comps = [by[n] for n in ce.trace.components]
    pred = None
    if ce.kind == "invariant":
        text = cex.get("predicate") or (c.get("spec") or {}).get("options", {}).get("predicate")
        if not isinstance(text, str):
            return AuditItem(name, "failed", "an invariant counterexample without its predicate")
        try:
            pred = bind(text, comps)
        except VerifierError as exc:
            return AuditItem(name, "failed", f"predicate: {exc}")
    engine, delegated = c.get("engine"), c.get("delegated")
    who = claimant_of(engine if isinstance(engine, str) else None, delegated if isinstance(delegated, str) else None)
    conf = confirm_claim(ce, comps, who, predicate=pred, limits=limits)
    if conf.undecided:
        return AuditItem(name, "undecided", f"the trace replays on the certified model, but its claim could not be "
                                            f"settled (claimed by the {who} engine): {conf.message}")
    return AuditItem(name, "ok" if conf.ok else "failed", f"replayed on the certified model: {conf.message}")


def audit(path: str | Path, *, rerun: bool = False, solver: str | None = None, timeout: float | None = None) -> Audit:
    """Re-validate a certificate without trusting it.

    Parameters
    ----------
    path : path
        The certificate.
    rerun : bool
        Also run every check again on the certified model copies and compare
        verdicts and figures (as long as the original run).
    solver : str, optional
        Backend for the proof-certificate checker.
    timeout : float, optional
        Seconds each counterexample's replay and settlement may take (default: the
        settlement's own bound, :data:`verifier.checks.runners.SETTLE_SECONDS`); a
        claim not settled in time is ``undecided``.

    Returns
    -------
    Audit

    Raises
    ------
    CertificateFileError
        The file is not a usable certificate at all.
    """
    from ..formats.wmod import read_wmod

    path = Path(path)
    cert = load_baseline(path)
    base = path.parent
    items: list[AuditItem] = []
    copies = {}
    for m in cert["models"]:
        copy = _audit_copy(base, m, "model", "", items)
        if copy is None:
            continue
        try:
            copies[m["path"]] = (copy, read_wmod(copy))
        except VerifierError as exc:
            items.append(AuditItem(f"model {m['copy']}", "failed", f"cannot be read: {exc}"))
    inputs = {}
    for m in cert.get("inputs", []):
        copy = _audit_copy(base, m, "input", f" ({m.get('role', 'file')})", items)
        if copy is not None:
            inputs[m["path"]] = copy
    props = cert["properties"]
    pfile = base / str(props.get("path", ""))
    if is_file(pfile) and props.get("sha256"):
        same = sha256_file(pfile) == props["sha256"]
        items.append(AuditItem(f"input {props['path']}", "note", "unchanged since certification" if same else "changed since certification"))
        if same:
            items += _spec_items(cert, pfile, base)
    compiled: dict = {}
    for c in cert["checks"]:
        v = c["verdict"]
        if v == "fail" and not c.get("counterexample") and not c.get("reason"):
            items.append(AuditItem(f"check {c['name']}", "failed", "a failing check with neither counterexample nor reason"))
        if c.get("counterexample") and c.get("inputs"):
            items.append(_mission_replay_item(c, copies, inputs))
        elif c.get("counterexample"):
            if c["model"] not in copies:
                items.append(AuditItem(f"counterexample {c['name']}", "failed", "its model is not among the certified copies"))
            else:
                items.append(_replay_item(c, _model_for(c, copies, compiled), _audit_limits(timeout)))
        proof = c.get("proof")
        if proof:
            items.append(_proof_item(c, proof, base, cert, copies, inputs, solver))
        else:
            missing = _missing_proof_item(c)
            if missing is not None:
                items.append(missing)
    if rerun:
        items += _rerun_items(cert, copies, inputs)
    return Audit(str(path), tuple(items))


def _audit_limits(timeout: float | None):
    """The limits of one counterexample's settlement in an audit (a deadline when ``timeout`` is given)."""
    from ..resources import Limits

    return Limits() if timeout is None else Limits(deadline=time.monotonic() + timeout)


def _model_for(c: Mapping[str, Any], copies: Mapping[str, Any], compiled: dict):
    """The certified copy of ``c``'s model compiled as the check compiled it (its ``params``), cached;
    a :class:`VerifierError` (returned, not raised) when it does not compile."""
    from ..formats.wmod import read_wmod

    copy, model = copies[c["model"]]
    params = _check_params(c)
    if not params:
        return model
    key = (str(copy), repr(sorted(params.items())))
    if key not in compiled:
        try:
            compiled[key] = read_wmod(copy, params=params)
        except VerifierError as exc:
            compiled[key] = exc
    return compiled[key]


def _audit_copy(base: Path, m: Mapping[str, Any], what: str, suffix: str, items: list) -> Path | None:
    """Audit the certified copy of a model or input entry (hash), and note whether the original changed."""
    copy = base / m["copy"]
    if not is_file(copy):
        items.append(AuditItem(f"{what} {m['copy']}", "failed", "the certified copy is missing"))
        return None
    sha = sha256_file(copy)
    if sha != m["sha256"]:
        items.append(AuditItem(f"{what} {m['copy']}", "failed", f"SHA-256 {sha[:16]}... differs from the recorded {str(m['sha256'])[:16]}..."))
        return None
    items.append(AuditItem(f"{what} {m['copy']}", "ok", f"SHA-256 {sha[:16]}... as recorded{suffix}"))
    cur = base / m["path"]
    if is_file(cur):
        same = sha256_file(cur) == m["sha256"]
        items.append(AuditItem(f"input {m['path']}", "note", "unchanged since certification" if same else "changed since certification (run verifier certify)"))
    return copy


def _is_generic(c: Mapping[str, Any]) -> bool:
    """Check ``c`` of a baseline is a mission-generic one (``mission = "any"``)."""
    v = ((c.get("spec") or {}).get("options") or {}).get("mission")
    return (v[0] if isinstance(v, list) and len(v) == 1 else v) == "any"


def _mission_replay_item(c, copies, inputs) -> AuditItem:
    """A mission counterexample replayed by the reference simulator on the certified copies."""
    from ..mission.simulator import build_simulator

    name = f"counterexample {c['name']}"
    cex = c["counterexample"]
    files = c["inputs"]
    setup, claim = cex.get("setup") or {}, cex.get("claim")
    if _is_generic(c):
        return _generic_replay_item(c, copies, inputs)
    if c["model"] not in copies or files.get("policy") not in inputs or files.get("mission") not in inputs:
        return AuditItem(name, "failed", "its model, policy or mission is not among the certified copies")
    if not claim or not isinstance(cex.get("steps"), list):
        return AuditItem(name, "failed", "a mission counterexample without its claim or steps")
    if setup.get("supervisors", "specs") != "specs" or setup.get("plants") or setup.get("specs"):
        return AuditItem(name, "skipped", "the simulator replays setups with the model's specifications as supervisors only")
    try:
        order = tuple(int(x) for x in str(setup.get("order", "")).split(",") if x) or None
        env = str(inputs[files["environment"]]) if files.get("environment") in inputs else "free"
        sim = build_simulator(copies[c["model"]][0], inputs[files["policy"]], inputs[files["mission"]],
                              order=order, nominal=tuple(setup.get("nominal", ())), environment=env)
        conf = sim.confirm(cex["steps"], claim, initial=cex.get("initial"))
    except (VerifierError, ValueError, KeyError, TypeError) as exc:
        return AuditItem(name, "failed", f"cannot be replayed: {exc}")
    return AuditItem(name, "ok" if conf.ok else "failed", f"replayed by the reference simulator on the certified copies: {conf.message}")


def _generic_replay_item(c, copies, inputs) -> AuditItem:
    """A mission-generic counterexample: its concrete mission is of the check's class of missions, and the
    reference simulator replays the trace on that mission (certified model, policy and environment copies)."""
    import tempfile

    from ..formats.mission import parse_mission
    from ..formats.properties import CheckSpec
    from ..mission.generic import abstract_of, successors
    from ..mission.generic_setup import generic_options
    from ..mission.plan_events import plan_tasks
    from ..mission.simulator import build_simulator

    name = f"counterexample {c['name']}"
    cex = c["counterexample"]
    files = c["inputs"]
    setup, claim = cex.get("setup") or {}, cex.get("claim")
    if c["model"] not in copies or files.get("policy") not in inputs:
        return AuditItem(name, "failed", "its model or policy is not among the certified copies")
    if not claim or not isinstance(cex.get("steps"), list):
        return AuditItem(name, "failed", "a mission counterexample without its claim or steps")
    if not isinstance(setup.get("mission_text"), str):
        return AuditItem(name, "failed", "a mission-generic counterexample without its concrete mission (setup.mission_text)")
    if setup.get("supervisors", "specs") != "specs" or setup.get("plants") or setup.get("specs"):
        return AuditItem(name, "skipped", "the simulator replays setups with the model's specifications as supervisors only")
    try:
        opts = generic_options(CheckSpec(c["name"], c["kind"], Path(copies[c["model"]][0]),
                                         dict((c.get("spec") or {}).get("options") or {})))
        mission = parse_mission(setup["mission_text"], source="setup.mission_text")
        order = tuple(int(x) for x in str(setup.get("order", "")).split(",") if x) or tuple(mission.numbers)
        seq = [abstract_of(t) for t in plan_tasks(mission, order)]
        outside = [f"{a.label} -> {b.label}" for a, b in zip(seq, seq[1:]) if b not in successors(a, opts)]
        if outside or not seq or seq[-1].kind.value != "return" or seq[0].kind.value != "descent":
            return AuditItem(name, "failed", "its concrete mission is not of the check's class of missions"
                             + (f" ({outside[0]})" if outside else ""))
        env = str(inputs[files["environment"]]) if files.get("environment") in inputs else "free"
        with tempfile.TemporaryDirectory(prefix="verifier-audit-") as tmp:
            mpath = Path(tmp) / "mission.txt"
            mpath.write_text(setup["mission_text"], encoding="utf-8")
            sim = build_simulator(copies[c["model"]][0], inputs[files["policy"]], mpath, order=order,
                                  nominal=tuple(setup.get("nominal", ())), environment=env)
            conf = sim.confirm(cex["steps"], claim, initial=cex.get("initial"))
    except (VerifierError, ValueError, KeyError, TypeError) as exc:
        return AuditItem(name, "failed", f"cannot be replayed: {exc}")
    return AuditItem(name, "ok" if conf.ok else "failed",
                     f"its concrete mission ({len(seq)} tasks) is of the check's class; replayed by the reference "
                     f"simulator on it with the certified copies: {conf.message}")


#: Check kind -> (the verdict a proof certificate establishes, the certificate's property kind).
#: ``nonblocking`` is absent: the SAT engine proves no nonblocking (it delegates livelocks), and
#: the explicit kinds are evidenced by their exhaustive search (``--rerun``), never by a proof.
PROOF_KINDS = {
    "controllable": ("pass", "controllable"),
    "invariant": ("pass", "invariant"),
    "mission-invariant": ("pass", "mission-invariant"),
    "no-stall": ("pass", "no-stall"),
    "mission-reachable": ("fail", "mission-reachable"),  # the goal proved unreachable
    # mission-generic passes only (mission = "any"; verifier.mission.generic_certificate)
    "mission-nonblocking": ("pass", "mission-nonblocking"),
    "nominal-completion": ("pass", "nominal-completion"),
    # with a battery (verifier.mission.replan_certificate; mission-invariant too)
    "energy-safe": ("pass", "energy-safe"),
    "replan-feasible": ("pass", "replan-feasible"),
}


def _proved_verdict(c: Mapping[str, Any]) -> str:
    return "pass" if c["verdict"] == "mismatch" else c["verdict"]


def _missing_proof_item(c: Mapping[str, Any]) -> AuditItem | None:
    """A check decided by the SAT engine in the direction a proof establishes must carry its proof."""
    from ..mission.replan_certificate import REPLAN_CERT_KINDS

    want = PROOF_KINDS.get(c["kind"])
    if _is_generic(c) and want is not None and want[0] == _proved_verdict(c):
        return AuditItem(f"proof {c['name']}", "failed", f"the mission-generic check '{c['name']}' ({c['verdict']}) "
                         "carries no proof certificate")
    if (_is_battery(c) and c.get("engine") != "sat" and c["kind"] in REPLAN_CERT_KINDS
            and _proved_verdict(c) == "pass"):  # the explicit engine writes these proofs under certify
        return AuditItem(f"proof {c['name']}", "failed", f"the check with a battery '{c['name']}' "
                         f"({c['verdict']}) carries no proof certificate")
    if c.get("engine") != "sat" or want is None or want[0] != _proved_verdict(c):
        return None
    name = f"proof {c['name']}"
    method = (c.get("spec") or {}).get("options", {}).get("method")
    if c["kind"] not in ("controllable", "invariant") and c.get("method") == "kind" and method in ("kind", ["kind"]):
        return AuditItem(name, "skipped", "a k-induction proof of a mission kind is not written as a certificate: "
                                          "only --rerun re-checks it")
    return AuditItem(name, "failed", f"check '{c['name']}' was decided by the SAT engine ({c['verdict']}) "
                                     "but carries no proof certificate")


def recorded_spec(c: Mapping[str, Any], model_path: Path, inputs: Mapping[str, Path] | None = None):
    """The :class:`~verifier.formats.properties.CheckSpec` a baseline records for check ``c``, on ``model_path``.

    ``inputs`` maps the recorded input paths to files to use instead (the
    certified copies); the check's policy and mission options then name them.
    """
    from ..formats.properties import CheckSpec

    spec = c.get("spec") or {}
    options = dict(spec.get("options", {}))
    for role, rel in (c.get("inputs") or {}).items():
        if inputs and rel in inputs:
            options[role] = str(resolved(inputs[rel]))
    return CheckSpec(c["name"], c["kind"], Path(model_path), options, dict(spec.get("expect") or {}),
                     bool(spec.get("stop_early")), spec.get("limit_states"), str(spec.get("description") or ""))


def _expected_property(c: Mapping[str, Any], model, cert: Mapping[str, Any], base: Path, copy: Path,
                       inputs: Mapping[str, Path]) -> dict:
    """What a proof attached to check ``c`` must prove, as the check selects it from the model copy.

    ``{"kind", "plants", "specs", "predicate"}`` (component names; for
    ``invariant`` the roles do not matter) and, for mission kinds, ``joint``:
    the supervisors, specifications, via, nominal, wait_for, order, and the
    SHA-256 and copy of the policy and mission files.

    Raises
    ------
    VerifierError
        The recorded specification selects nothing valid on the model copy.
    """
    kind = c["kind"]
    cs = recorded_spec(c, copy, inputs)
    if kind == "controllable":
        pl, sp = cs.patterns("plants"), cs.patterns("specs")
        plants = model.select(pl, what="plant") if pl else model.plants
        specs = model.select(sp, what="specification") if sp else model.specifications
        return {"kind": kind, "plants": [a.name for a in plants], "specs": [a.name for a in specs], "predicate": None}
    if kind == "invariant":
        comps = model.select(cs.patterns("components"))
        return {"kind": kind, "plants": [a.name for a in comps], "specs": [], "predicate": cs.options.get("predicate")}
    from ..mission.setup import DEFAULT_NOMINAL, option, option_list

    pl, sp = option_list(cs, "plants"), option_list(cs, "specs")
    plants = model.select(pl, what="plant") if pl else model.plants
    specs = model.select(sp, what="specification") if sp else model.specifications
    sup = option(cs, "supervisors", "specs", ("specs", "local"))
    names = [a.name for a in specs]
    if _is_generic(c):
        return _expected_generic(c, cs, cert, base, inputs, plants, names, sup)
    if _is_battery(c):
        return _expected_battery(c, cs, cert, base, plants, names, sup)
    predicate = {"mission-invariant": cs.options.get("predicate"), "mission-reachable": option(cs, "goal", "goal == plan"),
                 "no-stall": None}[kind]
    if isinstance(predicate, list) and len(predicate) == 1:
        predicate = predicate[0]
    files = {}
    ins = {i["path"]: i for i in cert.get("inputs", [])}
    for role in ("policy", "mission"):
        rel = (c.get("inputs") or {}).get(role)
        if rel not in ins:
            raise CertificateFileError(f"check '{c['name']}': its {role} file is not recorded")
        files[role] = {"sha256": ins[rel]["sha256"], "copy": resolved(base / ins[rel]["copy"])}
    order_text = option(cs, "order", "optimal")
    if order_text == "optimal":
        from ..formats.mission import read_mission
        from ..mission.planner import plan as optimal_plan

        order = tuple(optimal_plan(read_mission(files["mission"]["copy"])).order)
    else:
        try:
            order = tuple(int(x.strip().lstrip("Ff")) for x in str(order_text).split(",") if x.strip())
        except ValueError:
            raise CertificateFileError(f"check '{c['name']}': 'order' {order_text!r} is not a phase order") from None
    joint = {
        "supervisors": sup,
        "specifications": names,
        "via": option(cs, "via", "nominal" if kind == "mission-reachable" else "any", ("nominal", "any")),
        "nominal": list(option_list(cs, "nominal", DEFAULT_NOMINAL)),
        "wait_for": list(option_list(cs, "wait_for")) if kind == "no-stall" else [],
        "order": order,
        **files,
    }
    return {"kind": kind, "plants": [a.name for a in plants],
            "specs": names if sup == "specs" else [f"S_{n}" for n in names], "predicate": predicate, "joint": joint}


def _is_battery(c: Mapping[str, Any]) -> bool:
    """Check ``c`` of a baseline runs on the joint system with the battery (:mod:`verifier.checks.mission_replan`)."""
    opts = (c.get("spec") or {}).get("options") or {}
    return opts.get("battery") is not None or c.get("kind") in ("energy-safe", "replan-feasible")


def _recorded_files(c, cert, base: Path, roles) -> dict:
    ins = {i["path"]: i for i in cert.get("inputs", [])}
    files = {}
    for role in roles:
        rel = (c.get("inputs") or {}).get(role)
        if rel is None:
            continue
        if rel not in ins:
            raise CertificateFileError(f"check '{c['name']}': its {role} file is not recorded")
        files[role] = {"sha256": ins[rel]["sha256"], "copy": resolved(base / ins[rel]["copy"])}
    return files


def _expected_battery(c, cs, cert, base: Path, plants, names, sup) -> dict:
    """:func:`_expected_property` of a check with a battery (``joint.battery`` and the consumption file)."""
    from ..formats.mission import read_mission
    from ..mission.energy import load_energy
    from ..mission.planner import plan as optimal_plan
    from ..mission.setup import DEFAULT_GOAL, DEFAULT_NOMINAL, option, option_list

    kind = c["kind"]
    files = _recorded_files(c, cert, base, ("policy", "mission", "consumption", "environment"))
    for role in ("policy", "mission", "consumption"):
        if role not in files:
            raise CertificateFileError(f"check '{c['name']}': its {role} file is not recorded")
    order_text = option(cs, "order", "optimal")
    try:
        order = (tuple(optimal_plan(read_mission(files["mission"]["copy"])).order) if order_text == "optimal"
                 else tuple(int(x.strip().lstrip("Ff")) for x in str(order_text).split(",") if x.strip()))
        res, tol = option(cs, "resolution"), option(cs, "tolerance")
        e = load_energy(files["consumption"]["copy"], battery=float(option(cs, "battery")),
                        resolution=None if res is None else float(res), tolerance=None if tol is None else float(tol))
    except (ValueError, TypeError):
        raise CertificateFileError(f"check '{c['name']}': its order or battery figures are not numbers") from None
    one = (lambda v: v[0] if isinstance(v, list) and len(v) == 1 else v)
    nominal = list(option_list(cs, "nominal", DEFAULT_NOMINAL))
    joint = {"supervisors": sup, "specifications": names, "via": "any",
             "nominal": nominal, "wait_for": [],
             "order": order, **files,
             "battery": {"battery": e.battery, "resolution": e.resolution, "tolerance": e.tolerance,
                         "margin": option(cs, "margin", "nominal"), "replanning": option(cs, "replanning", "true") == "true",
                         "monitor": option(cs, "monitor", "false") == "true"}}
    predicate = one(cs.options.get("predicate")) if kind == "mission-invariant" else None
    # the liveness kinds and no-stall: the goal, the events and the region their certificates are about
    if kind == "mission-nonblocking":
        joint["via"] = option(cs, "via", "nominal", ("nominal", "any"))
        predicate = option(cs, "goal", DEFAULT_GOAL)
    elif kind == "nominal-completion":
        joint.update(via=None, assume=list(option_list(cs, "assume", nominal)),
                     **{"from": option(cs, "from", "initial", ("initial", "reachable"))})
        predicate = option(cs, "goal", DEFAULT_GOAL)
    elif kind == "no-stall":
        joint.update(via=option(cs, "via", "any", ("nominal", "any")), wait_for=list(option_list(cs, "wait_for")))
    return {"kind": kind, "plants": [a.name for a in plants],
            "specs": names if sup == "specs" else [f"S_{n}" for n in names],
            "predicate": predicate, "joint": joint, "battery": True}


def _battery_binding_problems(joint, exp: Mapping[str, Any], p: Path) -> list[str]:
    if not isinstance(joint, dict) or not isinstance(joint.get("battery"), dict):
        return ["it is not a proof about the joint system with the battery (joint.battery), the check is"]
    out = _joint_binding_problems({k: v for k, v in joint.items()}, exp, p)
    if "from" in exp and joint.get("from") != exp["from"]:
        out.append(f"its from {joint.get('from')!r} is not the check's {exp['from']!r}")
    if "assume" in exp and _names(joint.get("assume", [])) != sorted(exp["assume"]):
        out.append(f"its assume {joint.get('assume')!r} are not the check's {list(exp['assume'])!r}")
    if joint["battery"] != exp["battery"]:
        out.append(f"its battery {joint['battery']!r} is not the check's {exp['battery']!r}")
    out += _file_binding_problems(joint, exp, p, ("consumption", "environment"))
    return out


def _expected_generic(c, cs, cert, base: Path, inputs, plants, names, sup) -> dict:
    """:func:`_expected_property` of a mission-generic check (``joint.mission = "any"`` and its class)."""
    from ..mission.generic_setup import generic_options
    from ..mission.setup import DEFAULT_GOAL, DEFAULT_NOMINAL, option, option_list

    kind = c["kind"]
    one = (lambda v: v[0] if isinstance(v, list) and len(v) == 1 else v)
    predicate = {"mission-invariant": one(cs.options.get("predicate")), "no-stall": None}.get(kind)
    if kind in ("mission-nonblocking", "nominal-completion"):
        predicate = option(cs, "goal", DEFAULT_GOAL)
    elif kind == "mission-reachable":
        predicate = option(cs, "goal", "goal == plan")
    ins = {i["path"]: i for i in cert.get("inputs", [])}
    files = {}
    for role in ("policy", "environment"):
        rel = (c.get("inputs") or {}).get(role)
        if rel is None:
            continue
        if rel not in ins:
            raise CertificateFileError(f"check '{c['name']}': its {role} file is not recorded")
        files[role] = {"sha256": ins[rel]["sha256"], "copy": resolved(base / ins[rel]["copy"])}
    if "policy" not in files:
        raise CertificateFileError(f"check '{c['name']}': its policy file is not recorded")
    nominal = list(option_list(cs, "nominal", DEFAULT_NOMINAL))
    joint = {"supervisors": sup, "specifications": names, "nominal": nominal,
             "wait_for": list(option_list(cs, "wait_for")) if kind == "no-stall" else [],
             "mission_class": generic_options(cs).describe(), **files}
    if kind == "nominal-completion":
        joint["via"] = None
        joint["assume"] = list(option_list(cs, "assume", nominal))
        joint["from"] = option(cs, "from", "initial", ("initial", "reachable"))
    else:
        joint["via"] = option(cs, "via", "nominal" if kind in ("mission-nonblocking", "mission-reachable") else "any",
                              ("nominal", "any"))
    return {"kind": kind, "plants": [a.name for a in plants],
            "specs": names if sup == "specs" else [f"S_{n}" for n in names], "predicate": predicate, "joint": joint,
            "generic": True}


def _generic_binding_problems(joint, exp: Mapping[str, Any], p: Path) -> list[str]:
    if not isinstance(joint, dict) or joint.get("mission") != "any":
        return ["it is not a proof about every mission (joint.mission \"any\"), the check is mission-generic"]
    out = []
    for key in ("supervisors", "via", "mission_class") + (("from",) if "from" in exp else ()):
        if joint.get(key) != exp[key]:
            out.append(f"its {key} {joint.get(key)!r} is not the check's {exp[key]!r}")
    for key in ("specifications", "nominal", "wait_for") + (("assume",) if "assume" in exp else ()):
        if _names(joint.get(key, [])) != sorted(exp[key]):
            out.append(f"its {key} {joint.get(key)!r} are not the check's {list(exp[key])!r}")
    out += _file_binding_problems(joint, exp, p, ("policy", "environment"))
    return out


def _file_binding_problems(joint, exp: Mapping[str, Any], p: Path, roles) -> list[str]:
    """Whether each input file a proof names (``joint[role]``) is the certified copy the check used (``exp[role]``)."""
    out = []
    for role in roles:
        entry, want = joint.get(role), exp.get(role)
        if want is None:
            if entry is not None:
                out.append(f"it names an {role} file, the check ran without one")
            continue
        if not isinstance(entry, dict):
            out.append(f"it names no {role} file")
            continue
        if entry.get("sha256") != want["sha256"]:
            out.append(f"its {role} SHA-256 {str(entry.get('sha256'))[:16]}... is not the certified copy's "
                       f"{want['sha256'][:16]}...")
        if not isinstance(entry.get("path"), str) or resolved(p.parent / entry["path"]) != want["copy"]:
            out.append(f"it names the {role} file {entry.get('path')!r}, not the certified copy")
    return out


def _names(v) -> list | None:
    return sorted(v) if isinstance(v, list) and all(isinstance(x, str) for x in v) else None


def _binding_problems(c, doc: Mapping[str, Any], p: Path, cert, base: Path, copies, inputs) -> list[str]:
    """Why proof certificate ``doc`` (the file ``p``) does not prove exactly the property of check ``c``."""
    want = PROOF_KINDS.get(c["kind"])
    if want is None:
        return [f"a '{c['kind']}' check is not decided by a proof certificate"]
    if want[0] != _proved_verdict(c):
        return [f"the check's verdict is {c['verdict']}; its proof would establish {want[0]}"]
    out = []
    prop, model = doc["property"], doc["model"]
    if prop.get("kind") != want[1]:
        out.append(f"it proves a '{prop.get('kind')}' property, the check is '{c['kind']}'")
    entry = next(m for m in cert["models"] if m["path"] == c["model"])
    copy = resolved(base / entry["copy"])
    if model.get("sha256") != entry["sha256"]:
        out.append(f"its model's SHA-256 {str(model.get('sha256'))[:16]}... is not the certified copy's "
                   f"{entry['sha256'][:16]}... ({entry['copy']})")
    if "embedded" in model:
        out.append(f"it embeds its model instead of naming the certified copy {entry['copy']}")
    elif not isinstance(model.get("path"), str) or resolved(p.parent / model["path"]) != copy:
        out.append(f"it names the model {model.get('path')!r}, not the certified copy {entry['copy']}")
    if c["model"] not in copies:
        return out + ["the check's model is not among the certified copies"]
    if not c.get("spec"):
        return out + ["the check records no specification to bind its proof to"]
    try:
        exp = _expected_property(c, copies[c["model"]][1], cert, base, copies[c["model"]][0], inputs)
    except (VerifierError, ValueError) as exc:
        return out + [f"the check's specification selects nothing valid on the certified copy: {exc}"]
    if exp["kind"] == "invariant":  # the roles of an invariant's components do not matter
        got = _names(list(prop.get("plants") or []) + list(prop.get("specs") or []))
        if got != sorted(exp["plants"]):
            out.append(f"it is about the components {got}, the check's are {sorted(exp['plants'])}")
    else:
        for role in ("plants", "specs"):
            if _names(prop.get(role)) != sorted(exp[role]):
                out.append(f"its {role} {_names(prop.get(role))} are not the check's {sorted(exp[role])}")
    if prop.get("predicate") != exp["predicate"]:
        out.append(f"it proves the predicate {prop.get('predicate')!r}, the check's is {exp['predicate']!r}")
    if exp.get("generic"):
        out += _generic_binding_problems(doc.get("joint"), exp["joint"], p)
    elif exp.get("battery"):
        out += _battery_binding_problems(doc.get("joint"), exp["joint"], p)
    elif "joint" in exp:
        if (doc.get("joint") or {}).get("mission") == "any":
            return out + ["it is a proof about every mission (mission \"any\"), the check is of one mission"]
        if (doc.get("joint") or {}).get("battery") is not None:
            return out + ["it is a proof about the joint system with the battery, the check has none"]
        out += _joint_binding_problems(doc.get("joint"), exp["joint"], p)
    elif "joint" in doc:
        out.append("it is a proof about a mission's joint system, the check is not a mission check")
    return out


def _joint_binding_problems(joint, exp: Mapping[str, Any], p: Path) -> list[str]:
    if not isinstance(joint, dict):
        return ["a mission proof without its 'joint' section"]
    out = []
    for key in ("supervisors", "via"):
        if joint.get(key) != exp[key]:
            out.append(f"its {key} {joint.get(key)!r} is not the check's {exp[key]!r}")
    for key in ("specifications", "nominal", "wait_for"):
        if _names(joint.get(key, [])) != sorted(exp[key]):
            out.append(f"its {key} {joint.get(key)!r} are not the check's {list(exp[key])!r}")
    try:
        order = tuple(int(x) for x in str(joint.get("order", "")).split(",") if x.strip())
    except ValueError:
        order = None
    if order != exp["order"]:
        out.append(f"its plan order {joint.get('order')!r} is not the check's {','.join(map(str, exp['order']))}")
    for role in ("policy", "mission"):
        entry = joint.get(role)
        if not isinstance(entry, dict):
            out.append(f"it names no {role} file")
            continue
        if entry.get("sha256") != exp[role]["sha256"]:
            out.append(f"its {role} SHA-256 {str(entry.get('sha256'))[:16]}... is not the certified copy's "
                       f"{exp[role]['sha256'][:16]}...")
        if not isinstance(entry.get("path"), str) or resolved(p.parent / entry["path"]) != exp[role]["copy"]:
            out.append(f"it names the {role} file {entry.get('path')!r}, not the certified copy")
    return out


def _proof_item(c, proof, base: Path, cert, copies, inputs, solver) -> AuditItem:
    """A proof certificate: its copy and hash, that it proves exactly the check's property, and its validation."""
    name = f"proof {c['name']}"
    p = base / proof.get("copy", "")
    if not is_file(p):
        return AuditItem(name, "failed", "the proof certificate copy is missing")
    if sha256_file(p) != proof.get("sha256"):
        return AuditItem(name, "failed", "the proof certificate does not have its recorded SHA-256")
    try:
        from ..sat.certificate import load_certificate
        from .proofs import validate_certificate as validate
    except ImportError:  # the SAT engine's checker is not available
        return AuditItem(name, "skipped", "no proof-certificate checker (verifier.sat.certificate) in this installation")
    try:
        doc = load_certificate(p)
    except VerifierError as exc:
        return AuditItem(name, "failed", f"unusable proof certificate: {exc}")
    wrong = _binding_problems(c, doc, p, cert, base, copies, inputs)
    if wrong:
        return AuditItem(name, "failed", f"the proof does not prove the property of check '{c['name']}': "
                                         + "; ".join(wrong))
    model = copies.get(c["model"])
    try:
        v = validate(p, model=None if model is None else model[0], solver=solver)
    except VerifierError as exc:
        return AuditItem(name, "failed", f"unusable proof certificate: {exc}")
    return AuditItem(name, "ok" if v.valid else "failed",
                     f"proves the check's property; proof certificate: {v.message} ({v.solver})")


def _spec_items(cert, pfile: Path, base: Path) -> list[AuditItem]:
    """Each check's recorded specification against the (unchanged) property file it comes from."""
    from ..formats.properties import load_properties

    try:
        pf = load_properties(pfile)
    except VerifierError as exc:
        return [AuditItem(f"input {cert['properties']['path']}", "failed", f"cannot be read: {exc}")]
    mine = {sp.name: sp for sp in pf.checks}
    out = []
    for c in cert["checks"]:
        name = f"spec {c['name']}"
        sp = mine.get(c["name"])
        if sp is None:
            out.append(AuditItem(name, "failed", "the certified property file has no check of this name"))
            continue
        want = {"kind": sp.kind, "options": json.loads(json_dumps(dict(sp.options))), "expect": dict(sp.expect),
                "stop_early": sp.stop_early, "limit_states": sp.limit_states, "model": _rel(sp.model, base)}
        rec = c.get("spec") or {}
        got = {"kind": rec.get("kind"), "options": rec.get("options"), "expect": rec.get("expect", {}),
               "stop_early": rec.get("stop_early", False), "limit_states": rec.get("limit_states"), "model": c["model"]}
        diff = [k for k in want if want[k] != got[k]]
        out.append(AuditItem(name, "failed" if diff else "ok",
                             f"differs from the certified property file in: {', '.join(diff)}" if diff
                             else "as in the certified property file"))
    return out


def _rerun_items(cert, copies, inputs=None) -> list[AuditItem]:
    from .outcome import Context
    from .registry import run_check

    out = []
    for c in cert["checks"]:
        name = f"rerun {c['name']}"
        spec = c.get("spec")
        if not spec or c["model"] not in copies:
            out.append(AuditItem(name, "skipped", "no specification or model copy recorded"))
            continue
        copy, model = copies[c["model"]]
        files = c.get("inputs") or {}
        missing = [rel for rel in files.values() if rel not in (inputs or {})]
        if missing:
            out.append(AuditItem(name, "failed", f"input(s) not among the certified copies: {', '.join(missing)}"))
            continue
        cs = recorded_spec(c, copy, inputs)  # on the certified copies of the model, policy and mission files
        o = run_check(cs, Context(), model=model)
        got = o.to_json()
        diffs = [f"verdict {c['verdict']} -> {got['verdict']}"] if got["verdict"] != c["verdict"] else []
        for key in ("states", "transitions"):
            if got.get(key) != c.get(key):
                diffs.append(f"{key} {c.get(key)} -> {got.get(key)}")
        out.append(AuditItem(name, "failed" if diffs else "ok", "; ".join(diffs) or f"{got['verdict']}, same figures"))
    return out
