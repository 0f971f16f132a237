"""Proof certificates of the SAT engine: writing them and checking them independently.

Idea
----
A proof is only as good as its checker.  When IC3 (or k-induction) proves a
safety property, the evidence -- an inductive invariant as CNF over the state
atoms ``(component, state)`` -- is written as JSON together with what it is
about: the model file and its SHA-256, the components and their roles, the
property, and a description of the encoding.  :func:`validate` then re-checks
it from scratch, sharing no code with the engine's encoding
(:mod:`verifier.sat.encoding`): it re-reads the model, rebuilds the transition
relation with its *own* clauses (pairwise exactly-one, frame conditions as one
clause per state naming the component's events, no move variables), rebuilds
the bad states of the property, and asks a fresh solver of a *different*
backend (glucose4 for proofs made with CaDiCaL, CaDiCaL otherwise):

* ``init``: the initial state satisfies every clause (evaluated directly);
* ``property``: ``Inv ∧ Bad`` is unsatisfiable;
* ``consecution``: for every clause ``C``, ``Inv ∧ T ∧ ¬C'`` is unsatisfiable.

A ``k-induction`` certificate lists the strengthening clauses ``L`` (checked
like an invariant, minus the property) and ``k``; the checker re-runs the
base case (no bad state within ``k - 1`` steps) and the step case (``k + 1``
states, ``L`` everywhere, good in the first ``k``, pairwise distinct if the
certificate says so, bad in the last).

File format (``format: verifier-certificate``, ``version: 1``)::

    {"model": {"path": ..., "absolute": ..., "sha256": ...} or {"embedded": <wmod text>, "sha256": ...},
     "property": {"kind": "controllable", "plants": [...], "specs": [...], "predicate": null},
     "proof": {"kind": "invariant", "k": 1, "simple_path": false, "lemmas": 530},
     "encoding": {...}, "engine": {...},
     "clauses": [[["G_md", "R", false], ["G_m", "R", false]], ...]}

A literal ``[component, state, true]`` says the component is in that state,
``false`` that it is not.  For ``reachable`` the certificate proves the target
*unreachable* (the invariant ``not target``).

Mission kinds (``mission-invariant``, ``mission-reachable``, ``no-stall``): the
certificate also names the policy and mission files with their SHA-256; the
checker is :func:`verifier.mission.certificate.validate_joint` (the joint
transition relation with its own manager clauses).

Bounds: a certificate is a file from anywhere, so its checker refuses what
it could not check in reasonable space: files over :data:`MAX_CERTIFICATE_BYTES`,
more than :data:`MAX_CLAUSES` clauses or :data:`MAX_LITERALS` literals, and a
k-induction depth ``k`` over :data:`MAX_K` (the step case unrolls ``k + 1``
copies of the transition relation; the engine's default depth is 50).  Such
a file is a :class:`CertificateError` (exit code 2).  :func:`open_certificate`
takes a ``timeout``: the deadline (:attr:`OpenCertificate.deadline`) is
checked while the model is compiled, while the clauses are built and between
conflict-budget slices of every solver call (:func:`solve_by`), and its expiry
raises :class:`~verifier.errors.LimitReached` (``verifier certificate verify
--timeout``: exit code 3, the certificate neither valid nor invalid).

Limitations: the checker trusts the model reader and the predicate parser
(both shared with the engines) and PySAT's solvers; the transition relation
and the property encodings are its own.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from pysat.formula import IDPool
from pysat.solvers import Solver

from ..model.automaton import Automaton, ComponentKind
from ..errors import LimitReached, VerifierError
from ..formats.text import is_file, json_dumps, load_json, message_error, read_bytes
from ..fileio import write_text_atomic

__all__ = [
    "FORMAT",
    "VERSION",
    "MAX_CERTIFICATE_BYTES",
    "MAX_CLAUSES",
    "MAX_K",
    "MAX_LITERALS",
    "solve_by",
    "CertificateError",
    "Check",
    "Validation",
    "certificate_dict",
    "checker_solver",
    "load_certificate",
    "validate",
    "write_certificate",
]

FORMAT = "verifier-certificate"
VERSION = 1
_KINDS = ("controllable", "deadlock", "invariant", "reachable", "mission-invariant", "mission-reachable", "no-stall",
          "mission-nonblocking", "nominal-completion", "energy-safe", "replan-feasible")
#: Proof kinds: an IC3 invariant, k-induction, or an explicit set of states (mission-generic passes,
#: :mod:`verifier.mission.generic_certificate`; passes with a battery, :mod:`verifier.mission.replan_certificate`).
PROOF_KINDS = ("invariant", "k-induction", "states")
#: Largest certificate file read (bytes).
MAX_CERTIFICATE_BYTES = 64 << 20
#: Most clauses (lemmas) a certificate may list.
MAX_CLAUSES = 1_000_000
#: Most literals, over all clauses.
MAX_LITERALS = 4_000_000
#: Largest k of a k-induction certificate.
MAX_K = 1000


def solve_by(solver, assumptions, deadline: float | None) -> bool:
    """``solver.solve(assumptions)``; past ``deadline`` (monotonic), :class:`LimitReached`.

    The search runs in slices of a conflict budget (CaDiCaL in PySAT ignores
    ``interrupt``) and the deadline is checked between slices.
    """
    if deadline is None:
        return solver.solve(assumptions=assumptions)
    budget = 1000
    while True:
        now = time.monotonic()
        if now >= deadline:
            raise LimitReached("time limit reached while checking the certificate")
        solver.conf_budget(budget)
        r = solver.solve_limited(assumptions=assumptions)
        if r is not None:
            return r
        spent = max(time.monotonic() - now, 1e-3)
        budget = int(min(max(budget * 0.2 / spent, 100), 100_000))


def on_time(deadline: float | None) -> None:
    """:class:`LimitReached` once ``deadline`` (monotonic) has passed."""
    if deadline is not None and time.monotonic() >= deadline:
        raise LimitReached("time limit reached while checking the certificate")


class CertificateError(VerifierError):
    """A certificate file cannot be read: not JSON, wrong format, missing fields, no model."""


_cert_error = message_error(CertificateError)  # the error factory of verifier.formats.text for certificates


@dataclass(frozen=True)
class Check:
    """One obligation of a certificate and its outcome."""

    name: str
    ok: bool
    message: str = ""


@dataclass(frozen=True)
class Validation:
    """The outcome of :func:`validate`.

    Attributes
    ----------
    valid : bool
    checks : tuple of Check
    solver : str
        The backend of the checker.
    seconds : float
    message : str
    """

    valid: bool
    checks: tuple[Check, ...] = ()
    solver: str = ""
    seconds: float = 0.0
    message: str = ""

    def __bool__(self) -> bool:
        return self.valid

    def to_json(self) -> dict:
        return {
            "valid": self.valid,
            "message": self.message,
            "solver": self.solver,
            "seconds": round(self.seconds, 4),
            "checks": [{"name": c.name, "ok": c.ok, "message": c.message} for c in self.checks],
        }


def checker_solver(engine_solver: str) -> str:
    """A backend different from the one that produced the proof."""
    return "glucose4" if engine_solver.lower().startswith("cadical") else "cadical195"


# -- writing -------------------------------------------------------------------------------


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def certificate_dict(
    *,
    kind: str,
    plants: Sequence[Automaton],
    specs: Sequence[Automaton],
    predicate: str | None,
    proof,
    encoding: dict,
    engine: dict,
    model_file: str | Path | None = None,
) -> dict:
    """The JSON object of a certificate (see the module docstring).

    ``proof`` is a :class:`verifier.sat.encoding.Proof` whose atoms index
    ``plants + specs``.  Without ``model_file`` the components are embedded as
    a Waters module.
    """
    comps = tuple(plants) + tuple(specs)
    if model_file is not None:
        data = Path(model_file).read_bytes()
        model = {"path": str(model_file), "absolute": str(Path(model_file).resolve()), "sha256": _sha256(data)}
    else:
        from ..model.model import Model
        from ..formats.wmod import wmod_bytes

        data = wmod_bytes(Model.from_components("embedded", comps))
        model = {"embedded": data.decode("utf-8"), "sha256": _sha256(data)}

    def lit(c, q, value):
        a = comps[c]
        return [a.name, a.states[q], value]

    # a negative atom (c, ~q) of a cube (IC3's group widening) is the clause literal "c in q"
    clauses = [[lit(c, q, False) if q >= 0 else lit(c, ~q, True) for c, q in sorted(cube)] for cube in proof.cubes]
    return {
        "format": FORMAT,
        "version": VERSION,
        "model": model,
        "property": {
            "kind": kind,
            "plants": [a.name for a in plants],
            "specs": [a.name for a in specs],
            "predicate": predicate,
        },
        "proof": {"kind": proof.kind, "k": proof.k, "simple_path": proof.simple_path, "lemmas": proof.lemmas},
        "encoding": dict(
            encoding,
            literals="[component, state, true] = the component is in the state; false = it is not",
        ),
        "engine": engine,
        "clauses": clauses,
    }


def write_certificate(path: str | Path, cert: dict) -> Path:
    """Write ``cert`` (from :func:`certificate_dict`) as JSON, atomically; returns the path."""
    return write_text_atomic(Path(path), json_dumps(cert, indent=1) + "\n", make_parents=True)


# -- reading ---------------------------------------------------------------------------------


def load_certificate(path: str | Path) -> dict:
    """Read and shape-check a certificate file.

    Raises
    ------
    CertificateError
        Unreadable file, not JSON, wrong format or version, missing fields.
    """
    path = Path(path)
    cert = load_json(path, "certificate", error=_cert_error, max_bytes=MAX_CERTIFICATE_BYTES)
    if not isinstance(cert, dict) or cert.get("format") != FORMAT:
        raise CertificateError(f"{path}: not a {FORMAT} file")
    if cert.get("version") != VERSION:
        raise CertificateError(f"{path}: unsupported certificate version {str(cert.get('version'))[:40]!r}")
    for key in ("model", "property", "proof", "clauses"):
        if key not in cert:
            raise CertificateError(f"{path}: missing '{key}'")
    prop, proof, model = cert["property"], cert["proof"], cert["model"]
    if not isinstance(prop, dict) or not isinstance(prop.get("kind"), str) or prop["kind"] not in _KINDS:
        raise CertificateError(f"{path}: property kind must be one of {', '.join(_KINDS)}")
    for role in ("plants", "specs"):
        if not isinstance(prop.get(role), list) or not all(isinstance(n, str) for n in prop[role]):
            raise CertificateError(f"{path}: property needs '{role}', a list of component names")
    if not (prop.get("predicate") is None or isinstance(prop["predicate"], str)):
        raise CertificateError(f"{path}: property 'predicate' must be a string or null")
    if not isinstance(proof, dict) or not isinstance(proof.get("kind"), str) or proof["kind"] not in PROOF_KINDS:
        raise CertificateError(f"{path}: proof kind must be 'invariant', 'k-induction' or 'states'")
    k = proof.get("k", 1)
    if not isinstance(k, int) or isinstance(k, bool) or k < 1:
        raise CertificateError(f"{path}: proof 'k' must be a positive integer")
    if k > MAX_K:
        raise CertificateError(f"{path}: proof 'k' is {k:,}: more than the checker's limit of {MAX_K:,} "
                               "(the step case unrolls k + 1 copies of the transition relation)")
    if not isinstance(proof.get("simple_path", False), bool):
        raise CertificateError(f"{path}: proof 'simple_path' must be a boolean")
    if not isinstance(model, dict) or not isinstance(model.get("sha256"), str) or not (
            isinstance(model.get("path"), str) or isinstance(model.get("embedded"), str)):
        raise CertificateError(f"{path}: model needs 'sha256' and 'path' or 'embedded' (strings)")
    if not isinstance(cert.get("engine", {}), dict):
        raise CertificateError(f"{path}: 'engine' must be an object")
    joint = cert.get("joint")
    if joint is not None:
        if not isinstance(joint, dict):
            raise CertificateError(f"{path}: 'joint' must be an object")
        for key in ("policy", "mission"):
            e = joint.get(key)
            if key == "mission" and e == "any":  # every mission (verifier.mission.generic_certificate)
                continue
            if not isinstance(e, dict) or not isinstance(e.get("sha256"), str) or not isinstance(e.get("path"), str):
                raise CertificateError(f"{path}: 'joint.{key}' needs 'path' and 'sha256' (strings)")
        for key in ("specifications", "nominal", "wait_for"):
            if not isinstance(joint.get(key, []), list) or not all(isinstance(x, str) for x in joint.get(key, [])):
                raise CertificateError(f"{path}: 'joint.{key}' must be a list of names")
    clauses = cert["clauses"]
    if not isinstance(clauses, list):
        raise CertificateError(f"{path}: 'clauses' must be a list")
    if len(clauses) > MAX_CLAUSES:
        raise CertificateError(f"{path}: {len(clauses):,} clauses: more than the checker's limit of {MAX_CLAUSES:,}")
    literals = 0
    for cl in clauses:
        if not isinstance(cl, list) or not all(
            isinstance(lit, list)
            and len(lit) == 3
            and isinstance(lit[0], str)
            and isinstance(lit[1], str)
            and isinstance(lit[2], bool)
            for lit in cl
        ):
            raise CertificateError(f"{path}: a clause must be a list of [component, state, bool] literals")
        literals += len(cl)
    if literals > MAX_LITERALS:
        raise CertificateError(f"{path}: {literals:,} literals: more than the checker's limit of {MAX_LITERALS:,}")
    return cert


def _model_bytes(cert: dict, cert_path: Path, model_override: str | Path | None) -> tuple[bytes, str]:
    model = cert["model"]
    if model_override is not None:
        p = Path(model_override)
        return read_bytes(p, "model", error=_cert_error), str(p)
    if "embedded" in model:
        if not isinstance(model["embedded"], str):
            raise CertificateError("embedded model must be a string")
        return model["embedded"].encode("utf-8"), "<embedded>"
    p = Path(model["path"])
    candidates = [p] if p.is_absolute() else [p, cert_path.parent / p]
    if isinstance(model.get("absolute"), str):
        candidates.append(Path(model["absolute"]))
    candidates.append(cert_path.parent / p.name)
    for cand in candidates:
        if is_file(cand):
            return read_bytes(cand, "model", error=_cert_error), str(cand)
    raise CertificateError(f"{cert_path}: model file {model['path']} not found")


# -- the independent checker --------------------------------------------------------------


class ProductChecker:
    """The transition system and bad states, encoded independently of :mod:`verifier.sat.encoding`."""

    def __init__(self, plants, specs, kind, predicate):
        self.plants = tuple(plants)
        self.comps = self.plants + tuple(specs)
        self.kind = kind
        self.predicate = predicate
        self.pool = IDPool()
        kinds = {}
        for a in self.comps:
            for e in a.events:
                kinds.setdefault(e.name, e)
        self.events = list(kinds.values())

    def atom(self, c, q, t):
        return self.pool.id(("atom", c, q, t))

    def ev(self, name, t):
        return self.pool.id(("event", name, t))

    def lit(self, c, q, value, t):
        v = self.atom(c, q, t)
        return v if value else -v

    def exactly_one_state(self, t):
        out = []
        for c, a in enumerate(self.comps):
            vs = [self.atom(c, q, t) for q in range(a.n_states)]
            out.append(vs)
            out.extend([-vs[i], -vs[j]] for i in range(len(vs)) for j in range(i + 1, len(vs)))
        return out

    def initial(self):
        return [[self.atom(c, a.initial, 0)] for c, a in enumerate(self.comps)]

    def transition(self, t):
        out = []
        es = [self.ev(e.name, t) for e in self.events]
        out.append(es)
        out.extend([-es[i], -es[j]] for i in range(len(es)) for j in range(i + 1, len(es)))
        for c, a in enumerate(self.comps):
            mine = [self.ev(e.name, t) for e in a.events]
            for q in range(a.n_states):
                x, x1 = self.atom(c, q, t), self.atom(c, q, t + 1)
                out.append([-x, x1] + mine)  # no own event: stay
                for jl, e in enumerate(a.events):
                    target = int(a.delta[q, jl])
                    if target < 0:
                        out.append([-self.ev(e.name, t), -x])
                    else:
                        out.append([-self.ev(e.name, t), -x, self.atom(c, target, t + 1)])
        return out

    def _states_where(self, a, pred):
        return [q for q in range(a.n_states) if pred(q)]

    def bad(self, t):
        """``(literal, clauses)``: the literal implies that the state at ``t`` is bad."""
        out = []
        b = self.pool.id(("bad", t))
        if self.kind == "controllable":
            cases = []
            n_p = len(self.plants)
            for e in self.events:
                if not e.uncontrollable:
                    continue
                plants = [(c, a) for c, a in enumerate(self.comps[:n_p]) if a.has_event(e.name)]
                specs = [(c, a) for c, a in enumerate(self.comps) if c >= n_p and a.has_event(e.name)]
                for cs, s in specs:
                    y = self.pool.id(("case", e.name, cs, t))
                    cases.append(y)
                    col = s.event_index(e.name)
                    out.append([-y] + [self.atom(cs, q, t) for q in range(s.n_states) if s.delta[q, col] < 0])
                    for cp, p in plants:
                        colp = p.event_index(e.name)
                        out.append([-y] + [self.atom(cp, q, t) for q in range(p.n_states) if p.delta[q, colp] >= 0])
            out.append([-b] + cases)
        elif self.kind == "deadlock":
            out.append([-b] + [self.atom(c, q, t) for c, a in enumerate(self.comps) for q in range(a.n_states) if not a.marked[q]])
            for e in self.events:
                cl = [-b]
                for c, a in enumerate(self.comps):
                    if a.has_event(e.name):
                        col = a.event_index(e.name)
                        cl.extend(self.atom(c, q, t) for q in range(a.n_states) if a.delta[q, col] < 0)
                out.append(cl)
        else:
            v, cls = self.tseitin(self.predicate.ast, t)
            out.extend(cls)
            # invariant: bad = not predicate; reachable: bad = target
            out.append([-b, -v] if self.kind == "invariant" else [-b, v])
        return b, out

    def tseitin(self, node, t, leaf=None):
        """``(literal, clauses)`` of predicate AST ``node`` at time ``t`` (full equivalences).

        ``leaf(n)``, if given, may return the literals whose disjunction a leaf
        node stands for (``None``: the node is an automaton test, handled here).
        """
        index = {a.name: c for c, a in enumerate(self.comps)}
        clauses = []

        def go(n):
            tag = n[0]
            if tag == "const":
                v = self.pool.id(("const", n[1]))
                clauses.append([v] if n[1] else [-v])
                return v
            if tag == "not":
                return -go(n[1])
            v = self.pool.id(("node", id(n), t))
            if tag in ("and", "or"):
                kids = [go(m) for m in n[1]]
                if tag == "and":
                    clauses.extend([-v, k] for k in kids)
                    clauses.append([v] + [-k for k in kids])
                else:
                    clauses.append([-v] + kids)
                    clauses.extend([v, -k] for k in kids)
                return v
            atoms = leaf(n) if leaf is not None else None
            if atoms is None:
                c = index[n[1]]
                a = self.comps[c]
                if tag == "marked":
                    qs = [q for q in range(a.n_states) if a.marked[q]]
                else:
                    names = set(n[2])
                    qs = [q for q in range(a.n_states) if (a.states[q] in names) != n[3]]
                atoms = [self.atom(c, q, t) for q in qs]
            clauses.append([-v] + atoms)
            clauses.extend([v, -x] for x in atoms)
            return v

        return go(node), clauses

    def good(self, t):
        """Clauses forcing the state at ``t`` to be good: ``not bad`` made exact for the step case."""
        # bad literal b only *implies* badness; for "good" we need the converse: every case false.
        out = []
        if self.kind == "controllable":
            n_p = len(self.plants)
            for e in self.events:
                if not e.uncontrollable:
                    continue
                plants = [(c, a) for c, a in enumerate(self.comps[:n_p]) if a.has_event(e.name)]
                for cs, s in ((c, a) for c, a in enumerate(self.comps) if c >= n_p and a.has_event(e.name)):
                    col = s.event_index(e.name)
                    cl = [self.atom(cs, q, t) for q in range(s.n_states) if s.delta[q, col] >= 0]
                    for cp, p in plants:
                        colp = p.event_index(e.name)
                        cl.extend(self.atom(cp, q, t) for q in range(p.n_states) if p.delta[q, colp] < 0)
                    out.append(cl)
        elif self.kind == "deadlock":
            d = self.pool.id(("free", t))
            ens = []
            for e in self.events:
                y = self.pool.id(("enabled", e.name, t))
                ens.append(y)
                for c, a in enumerate(self.comps):
                    if a.has_event(e.name):
                        col = a.event_index(e.name)
                        out.append([-y] + [self.atom(c, q, t) for q in range(a.n_states) if a.delta[q, col] >= 0])
            for c, a in enumerate(self.comps):
                out.append([-d] + [self.atom(c, q, t) for q in range(a.n_states) if a.marked[q]])
            out.append([d] + ens)
        else:
            v, cls = self.tseitin(self.predicate.ast, t)
            out.extend(cls)
            out.append([v] if self.kind == "invariant" else [-v])
        return out

    def different(self, i, j):
        """States at times ``i`` and ``j`` differ (one auxiliary variable per component)."""
        out = []
        ds = []
        for c, a in enumerate(self.comps):
            d = self.pool.id(("differ", c, i, j))
            ds.append(d)
            out.extend([-d, -self.atom(c, q, i), -self.atom(c, q, j)] for q in range(a.n_states))
        out.append(ds)
        return out


@dataclass
class OpenCertificate:
    """A certificate read, with the model it names (its SHA-256 already compared).

    ``checks`` collects the obligations checked so far; :meth:`done` ends the
    validation with a :class:`Validation`.
    """

    path: Path
    cert: dict
    model: object  # verifier.model.model.Model, or None when the hash differs
    where: str
    sha256: str
    backend: str
    checks: list
    t0: float
    #: ``time.monotonic()`` value after which checking stops (:class:`LimitReached`), or None
    deadline: float | None = None

    @property
    def kind(self) -> str:
        return self.cert["property"]["kind"]

    def done(self, ok: bool, message: str) -> Validation:
        return Validation(ok, tuple(self.checks), self.backend, time.monotonic() - self.t0, message)


def open_certificate(path: str | Path, *, model: str | Path | None = None, solver: str | None = None,
                     timeout: float | None = None) -> OpenCertificate:
    """Read a certificate and its model; a model whose SHA-256 differs is recorded as a failed check.

    ``timeout`` (seconds) sets :attr:`OpenCertificate.deadline`, which the
    model's compilation and the validators honour.

    Raises
    ------
    CertificateError
        Unreadable certificate or model file, sizes over the bounds of the module note.
    LimitReached
        ``timeout`` expired while the model was compiled.
    """
    from ..errors import ModelError
    from ..formats.wmod import read_wmod

    from ..resources import Limits

    t0 = time.monotonic()
    deadline = None if timeout is None else t0 + timeout
    path = Path(path)
    cert = load_certificate(path)
    engine_solver = str(cert.get("engine", {}).get("solver", "cadical195"))
    backend = solver or checker_solver(engine_solver)
    data, where = _model_bytes(cert, path, model)
    sha = _sha256(data)
    oc = OpenCertificate(path, cert, None, where, sha, backend, [], t0, deadline)
    if sha != cert["model"]["sha256"]:
        oc.checks.append(Check("model", False, f"SHA-256 of {where} is {sha[:16]}..., certificate says {cert['model']['sha256'][:16]}..."))
        return oc
    try:
        oc.model = read_wmod(where if where != "<embedded>" else "embedded.wmod", data=data,
                             limits=None if deadline is None else Limits(deadline=deadline))
    except ModelError as exc:
        raise CertificateError(f"cannot read the certificate's model: {exc}") from None
    return oc


#: Kinds whose certificates are of the mission manager's joint system (:mod:`verifier.mission.certificate`).
JOINT_KINDS = ("mission-invariant", "mission-reachable", "no-stall", "mission-nonblocking", "nominal-completion",
               "energy-safe", "replan-feasible")


def validate(path: str | Path, *, model: str | Path | None = None, solver: str | None = None,
             timeout: float | None = None) -> Validation:
    """Check a certificate of the product (not of a mission's joint system) independently of the engine.

    Parameters
    ----------
    path : str or Path
        The certificate (JSON).
    model : str or Path, optional
        The model file, overriding the certificate's path (its SHA-256 must
        still match).
    solver : str, optional
        The checker's backend; by default one different from the engine's.
    timeout : float, optional
        Seconds before :class:`~verifier.errors.LimitReached`.

    Returns
    -------
    Validation
        ``valid`` is True iff the model matches and every obligation holds.

    Raises
    ------
    CertificateError
        If the certificate or its model cannot be read at all (a bad file,
        as opposed to an invalid certificate), or it certifies a joint system
        (validate those with :func:`verifier.checks.proofs.validate_certificate`).
    """
    oc = open_certificate(path, model=model, solver=solver, timeout=timeout)
    if oc.kind in JOINT_KINDS:
        raise CertificateError(f"{path}: a '{oc.kind}' certificate is of a mission's joint system: "
                               "validate it with verifier.checks.proofs.validate_certificate")
    return validate_product(oc)


def validate_product(oc: OpenCertificate) -> Validation:
    """The obligations of a product certificate (Init => Inv, Inv & T => Inv', Inv => P, or k-induction)."""
    from ..model.predicate import bind

    path, cert, checks, done, deadline = oc.path, oc.cert, oc.checks, oc.done, oc.deadline
    if cert["proof"]["kind"] == "states":
        raise CertificateError(f"{path}: a 'states' proof is of a mission-generic joint system, not of a product")
    if oc.model is None:
        return done(False, "the model file is not the one the certificate was made for")
    mdl, where, sha, backend = oc.model, oc.where, oc.sha256, oc.backend
    prop = cert["property"]
    byname = {a.name: a for a in mdl.components}
    missing = [n for n in prop["plants"] + prop["specs"] if n not in byname]
    if missing:
        checks.append(Check("model", False, f"unknown components: {', '.join(missing[:5])}"))
        return done(False, "the certificate names components the model does not have")
    plants = [byname[n] for n in prop["plants"]]
    specs = [byname[n] for n in prop["specs"]]
    if prop["kind"] == "controllable":
        wrong = [a.name for a in plants if a.kind is not ComponentKind.PLANT] + [
            a.name for a in specs if not a.kind.is_specification
        ]
        if wrong:
            checks.append(Check("model", False, f"components with another role in the model: {', '.join(wrong[:5])}"))
            return done(False, "plants and specifications do not match the model")
    checks.append(Check("model", True, f"{where} (SHA-256 {sha[:16]}...)"))
    predicate = None
    if prop["kind"] in ("invariant", "reachable"):
        if not isinstance(prop.get("predicate"), str):
            raise CertificateError(f"{path}: a {prop['kind']} certificate needs a predicate")
        predicate = bind(prop["predicate"], plants + specs)
    ck = ProductChecker(plants, specs, prop["kind"], predicate)
    comps = ck.comps
    cidx = {a.name: c for c, a in enumerate(comps)}
    clauses = []
    for n, cl in enumerate(cert["clauses"]):
        lits = []
        for comp, state, value in cl:
            c = cidx.get(comp)
            if c is None:
                checks.append(Check("clauses", False, f"clause {n}: unknown component '{comp}'"))
                return done(False, "a clause names an unknown component")
            try:
                q = comps[c].state_index(state)
            except KeyError:
                checks.append(Check("clauses", False, f"clause {n}: '{comp}' has no state '{state}'"))
                return done(False, "a clause names an unknown state")
            lits.append((c, q, value))
        clauses.append(lits)

    # init: every clause holds in the initial state
    init = [a.initial for a in comps]
    bad_init = [n for n, cl in enumerate(clauses) if not any((init[c] == q) == v for c, q, v in cl)]
    checks.append(Check("init", not bad_init, "every clause holds initially" if not bad_init else f"clause {bad_init[0]} is false initially"))
    if bad_init:
        return done(False, "the invariant does not hold in the initial state")

    proof = cert["proof"]

    def inv_at(t):
        return [[ck.lit(c, q, v, t) for c, q, v in cl] for cl in clauses]

    # consecution: Inv ∧ T ⇒ Inv'
    with Solver(name=backend) as s:
        s.append_formula(ck.exactly_one_state(0))
        s.append_formula(inv_at(0))
        s.append_formula(ck.transition(0))
        s.append_formula(ck.exactly_one_state(1))
        for n, cl in enumerate(clauses):
            if solve_by(s, [-ck.lit(c, q, v, 1) for c, q, v in cl], deadline):
                checks.append(Check("consecution", False, f"clause {n} is not preserved by a transition"))
                return done(False, "the invariant is not inductive")
        checks.append(Check("consecution", True, f"{len(clauses)} clauses inductive"))

    if proof["kind"] == "invariant":
        with Solver(name=backend) as s:
            s.append_formula(ck.exactly_one_state(0))
            s.append_formula(inv_at(0))
            b, cls = ck.bad(0)
            s.append_formula(cls)
            ok = not solve_by(s, [b], deadline)
        checks.append(Check("property", ok, "the invariant implies the property" if ok else "a state of the invariant is bad"))
        return done(ok, "every obligation holds" if ok else "the invariant does not imply the property")

    # k-induction: base case up to k-1, step case with k
    k = int(proof.get("k", 1))
    with Solver(name=backend) as s:
        s.append_formula(ck.initial())
        s.append_formula(ck.exactly_one_state(0))
        for t in range(k):
            on_time(deadline)
            if t > 0:
                s.append_formula(ck.transition(t - 1))
                s.append_formula(ck.exactly_one_state(t))
            b, cls = ck.bad(t)
            s.append_formula(cls)
            if solve_by(s, [b], deadline):
                checks.append(Check("base", False, f"a bad state is reachable in {t} steps"))
                return done(False, "the base case fails")
        checks.append(Check("base", True, f"no bad state within {k - 1} steps"))
    with Solver(name=backend) as s:
        for t in range(k + 1):
            on_time(deadline)
            s.append_formula(ck.exactly_one_state(t))
            s.append_formula(inv_at(t))
            if t < k:
                s.append_formula(ck.transition(t))
                s.append_formula(ck.good(t))
            if proof.get("simple_path"):
                for i in range(t):
                    s.append_formula(ck.different(i, t))
        b, cls = ck.bad(k)
        s.append_formula(cls)
        ok = not solve_by(s, [b], deadline)
    checks.append(Check("step", ok, f"the property is {k}-inductive" if ok else f"the step case fails for k = {k}"))
    return done(ok, "every obligation holds" if ok else "the step case fails")
