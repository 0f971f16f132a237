"""Certificates of mission-generic passes (``mission = "any"``) and their independent checker.

Design note
-----------
Idea (issue 20)
    A pass of a mission-generic check (:mod:`verifier.checks.mission_generic`)
    rests on the explicit search of the generic joint system
    (:func:`verifier.mission.generic.explore_generic`).  Its certificate is an
    *explicit inductive invariant*: the set ``Inv`` of joint states the check
    looked at (automaton states and the manager state ``mode|stage|pos|task|goal``),
    plus, for the liveness kinds, functions on ``Inv`` that a checker verifies
    edge by edge.  The checker (:func:`validate_generic`) recomputes every
    transition out of every state of ``Inv`` with its own code and checks:

    * ``init``: the initial joint state is in ``Inv``;
    * ``consecution``: every successor of a state of ``Inv`` (by every event,
      or by the check's allowed events when its region is the part reachable
      with them: ``via = "nominal"``, ``from = "initial"``) is in ``Inv``;
    * ``property``, per kind:

      - ``mission-invariant``: the predicate holds in every state of ``Inv``;
      - ``mission-reachable`` (a fail: the goal unreachable for every mission
        of the class): ``Inv`` is closed under the ``via`` events and the goal
        is false in every state of it;
      - ``no-stall``: in no state of ``Inv`` is the plan's next controllable
        event, in the plan mode, disabled by an automaton outside ``wait_for``;
      - ``mission-nonblocking``: a *rank* ``r >= 0`` per state, ``r = 0`` only
        where the goal holds, and every state with ``r > 0`` has a successor by
        an allowed event with a smaller rank (so a goal is reachable with
        allowed events from every state of ``Inv``);
      - ``nominal-completion``: the rank as above (events: the manager's and
        the assumed ones) and an *order* ``o`` on the states outside the goal:
        along every allowed edge between two such states that does not advance
        the plan past a task's end, ``o`` does not grow, and it falls along a
        manager (controllable) edge -- so no cycle outside the goal has a
        manager event.

    A certificate is the same file format as the SAT engine's
    (:mod:`verifier.sat.certificate`: ``format: verifier-certificate``, version
    1) with ``proof.kind = "states"``, no clauses, ``joint.mission = "any"`` and
    ``joint.mission_class`` (the options of
    :class:`~verifier.mission.generic.GenericOptions`), and a ``states``
    section: the component names (the ``manager`` last), per component the
    state names the rows index, and the rows, ranks and orders as
    zlib-compressed base64 of little-endian int32 arrays.  ``verifier
    certificate verify FILE`` and ``verifier certificate audit`` accept it.

What the checker trusts, what is its own
    It trusts the model, policy and environment readers, the closed loop's
    reachable states (:func:`verifier.mission.system.build_closed_loop`, only
    for the guard classes the manager is compiled over), the generic plan
    (:func:`~verifier.mission.generic.build_generic_plan`) and the manager's
    compilation (:class:`~verifier.mission.generic.GenericManager`: the tables
    ``select`` and ``next``, the guard atoms and classes, the choices at a
    task's end), and the predicate binder.  Its own: every transition
    (the automata's ``delta`` tables event by event, the guard class of a
    state from its atoms, the manager's tables, the choices expanded), set
    membership, the ranks and orders, the stall test.  It shares nothing with
    :mod:`verifier.mission.joint` (the search), the closed loop's transition
    columns or :mod:`verifier.mission.predicates`.

Limitations
    The certificate is as large as the invariant (tens of thousands of states
    for the AUV: a few hundred kilobytes compressed).  It proves the property
    of the *generic* system; what that implies for every concrete mission is
    the argument of :mod:`verifier.mission.generic` (the runner reports a
    liveness pass that the argument does not cover as ``unknown``, with no
    certificate).
"""

from __future__ import annotations

import base64
import fnmatch
import hashlib
import zlib
from pathlib import Path

import numpy as np

from ..sat.certificate import FORMAT, VERSION, CertificateError, Check, OpenCertificate, on_time, open_certificate
from ..formats.text import message_error, read_bytes
from .setup import option_path, portable_path

__all__ = ["GENERIC_CERT_KINDS", "generic_certificate", "validate_generic", "encode_array", "decode_array",
           "file_entry", "resolve_file", "hashed_file", "rebuild_generic"]

#: The kinds whose generic passes carry a certificate.
GENERIC_CERT_KINDS = ("mission-invariant", "no-stall", "mission-nonblocking", "nominal-completion", "mission-reachable")

#: Most states a certificate may list (the checker holds them all, with their successors).
MAX_STATES = 5_000_000


def encode_array(a: np.ndarray) -> str:
    """zlib-compressed base64 of ``a`` as little-endian int32 (row-major)."""
    return base64.b64encode(zlib.compress(np.ascontiguousarray(a, dtype="<i4").tobytes(), 6)).decode("ascii")


def decode_array(text, shape: tuple[int, ...], what: str, *, wide: bool = True) -> np.ndarray:
    """The int32 array of :func:`encode_array` (as int64; ``wide`` False: a read-only int32 view of the bytes, half
    the memory); CertificateError if it is not one of ``shape``."""
    if not isinstance(text, str):
        raise CertificateError(f"'states.{what}' must be a base64 string")
    want = int(np.prod(shape)) * 4
    try:
        d = zlib.decompressobj()
        raw = d.decompress(base64.b64decode(text.encode("ascii"), validate=True), want + 1)
    except (ValueError, zlib.error) as exc:
        raise CertificateError(f"'states.{what}': not zlib-compressed base64 ({exc})") from None
    if len(raw) != want or d.unconsumed_tail:
        raise CertificateError(f"'states.{what}': {len(raw):,} bytes, expected {want:,} (shape {shape})")
    a = np.frombuffer(raw, dtype="<i4").reshape(shape)
    return a.astype(np.int64) if wide else a


def file_entry(path) -> dict:
    """A certificate's reference to an input file: portable path, absolute path, SHA-256."""
    p = Path(path)
    return {"path": portable_path(p), "absolute": str(p.resolve()), "sha256": hashlib.sha256(p.read_bytes()).hexdigest()}


def generic_certificate(spec, setup, states: np.ndarray, *, predicate, via=None, nominal=(), wait_for=(),
                        assume=None, start=None, rank=None, order=None) -> dict:
    """The certificate of a generic pass (see the module note).

    ``states``: the ids (in ``setup.graph``) of the invariant; ``rank`` and
    ``order`` (per joint state of the graph, -1 where undefined) for the
    liveness kinds.
    """
    from ..formats.io import load_model
    from .setup import option_list

    cl, g, mgr = setup.cl, setup.graph, setup.manager
    states = np.asarray(states, dtype=np.int64)
    local = cl.local[g.state_cl[states]]
    used_m, m_idx = np.unique(g.state_m[states], return_inverse=True)
    rows = np.concatenate([local, m_idx.reshape(-1, 1)], axis=1)
    specs_used = [a.name for a in cl.components[cl.n_plants:]]
    if setup.files.get("supervisors") == "local":
        mdl = load_model(spec.model)
        specs_used = [a.name for a in mdl.plants_and_specs(None, option_list(spec, "specs"))[1]]
    joint = {
        "policy": file_entry(option_path(spec, "policy")),
        "mission": "any",
        "mission_class": setup.options.describe(),
        "order": "",
        "supervisors": setup.files["supervisors"],
        "specifications": specs_used,
        "via": via,
        "nominal": list(nominal),
        "wait_for": list(wait_for),
        "manager_states": mgr.n_states,
    }
    if assume is not None:
        joint["assume"] = list(assume)
        joint["from"] = start
    if cl.n_env:
        env = setup.environment
        joint["environment"] = {**file_entry(env.path), "name": env.name, "automata": list(cl.environment_names)}
    sec = {
        "components": list(cl.names) + ["manager"],
        "values": [list(a.states) for a in cl.components]
                  + [["|".join(str(x) for x in mgr.states[int(m)]) for m in used_m]],
        "count": int(states.size),
        "rows": encode_array(rows),
        "rank": None if rank is None else encode_array(np.asarray(rank)[states]),
        "order": None if order is None else encode_array(np.asarray(order)[states]),
        "encoding": "zlib-compressed base64 of little-endian int32; rows: count x len(components), each entry an "
                    "index into that component's values; rank, order: one entry per row (-1: none)",
    }
    return {
        "format": FORMAT,
        "version": VERSION,
        "model": file_entry(spec.model),
        "property": {
            "kind": spec.kind,
            "plants": [a.name for a in cl.components[: cl.n_plants - cl.n_env]],
            "specs": [a.name for a in cl.components[cl.n_plants:]],
            "predicate": predicate,
        },
        "joint": joint,
        "proof": {"kind": "states", "k": 1, "simple_path": False, "lemmas": 0, "states": int(states.size)},
        "encoding": {"states": "an explicit inductive invariant of the mission-generic joint system "
                               "(verifier.mission.generic_certificate)"},
        "engine": {"name": "explicit", "method": "bfs"},
        "clauses": [],
        "states": sec,
    }


# ------------------------------------------------------------------------------------------- the checker


def resolve_file(entry: dict, cert_path: Path) -> Path:
    """The file a :func:`file_entry` names, looked up as recorded, beside the certificate, or by its absolute path."""
    from ..formats.text import is_file

    p = Path(entry.get("path", ""))
    cands = [p] if p.is_absolute() else [p, cert_path.parent / p]
    if isinstance(entry.get("absolute"), str):
        cands.append(Path(entry["absolute"]))
    cands.append(cert_path.parent / p.name)
    for c in cands:
        if is_file(c):
            return c
    raise CertificateError(f"file {entry.get('path')} not found")


def hashed_file(entry, key: str, path: Path, checks) -> tuple[Path | None, bytes]:
    """Read the file of ``joint.KEY`` and record in ``checks`` whether its SHA-256 is the certified one."""
    if not isinstance(entry, dict) or not isinstance(entry.get("sha256"), str):
        raise CertificateError(f"{path}: 'joint.{key}' needs 'path' and 'sha256'")
    p = resolve_file(entry, path)
    data = read_bytes(p, f"{key} file", error=message_error(CertificateError))
    sha = hashlib.sha256(data).hexdigest()
    if sha != entry["sha256"]:
        checks.append(Check(key, False, f"SHA-256 of {p} is {sha[:16]}..., certificate says {entry['sha256'][:16]}..."))
        return None, data
    checks.append(Check(key, True, f"{p} (SHA-256 {sha[:16]}...)"))
    return p, data


def joint_components(joint: dict, prop: dict, mdl, path: Path, checks):
    """The environment automata, plants and specifications a joint certificate names.

    ``joint.environment`` (optional) is read from its hashed file; plants
    (``prop["plants"]``) and specifications (``joint["specifications"]``) are looked
    up in ``mdl``.  Returns ``(environment, plants, specs, None)``, or
    ``(None, None, None, why)`` when a file is not the certified one or a name is not
    in the model (the reason recorded in ``checks``); a malformed entry raises
    :class:`CertificateError`.
    """
    env_automata = ()
    if joint.get("environment") is not None:
        from ..errors import VerifierError
        from ..formats.io import read_model

        env_entry = joint["environment"]
        if not isinstance(env_entry, dict) or not isinstance(env_entry.get("automata"), list):
            raise CertificateError(f"{path}: 'joint.environment' needs 'path', 'sha256' and 'automata'")
        p, data = hashed_file(env_entry, "environment", path, checks)
        if p is None:
            return None, None, None, "the environment file is not the one the certificate was made for"
        try:
            env_by = {a.name: a for a in read_model(p, data).components}
            env_automata = tuple(env_by[str(n)] for n in env_entry["automata"])
        except (VerifierError, KeyError) as exc:
            raise CertificateError(f"{path}: cannot read the environment: {exc}") from None
    byname = {a.name: a for a in mdl.components}
    try:
        plants = [byname[n] for n in prop["plants"]]
        specs = [byname[n] for n in joint.get("specifications", [])]
    except KeyError as exc:
        checks.append(Check("model", False, f"unknown component {exc}"))
        return None, None, None, "the certificate names components the model does not have"
    return env_automata, plants, specs, None


def _options(mc, path):
    from ..formats.mission import Maneuver
    from .generic import MANEUVER_NAMES, GenericOptions

    if not isinstance(mc, dict):
        raise CertificateError(f"{path}: a mission-generic certificate needs 'joint.mission_class'")
    try:
        names = mc["tasks"]
        ms = mc["max_switches"]
        if not isinstance(names, list) or any(n not in MANEUVER_NAMES for n in names):
            raise ValueError("tasks")
        if ms is not None and (not isinstance(ms, int) or isinstance(ms, bool)):
            raise ValueError("max_switches")
        if mc["phases"] not in ("one", "many") or mc["missions"] not in ("feasible", "all"):
            raise ValueError("phases/missions")
        order = tuple(m for m in Maneuver if m in {MANEUVER_NAMES[n] for n in names})
        return GenericOptions(order, ms, mc["phases"] == "many", mc["missions"] == "feasible")
    except (KeyError, ValueError, TypeError) as exc:
        raise CertificateError(f"{path}: 'joint.mission_class' is not a class of missions ({exc})") from None


class _Stepper:
    """The joint transitions out of a set of states, computed from the automata and the manager's tables."""

    def __init__(self, cl, mgr, plan):
        self.cl, self.mgr, self.plan = cl, mgr, plan
        self.comps = cl.components
        self.events = cl.events
        self.atoms = list(mgr.atoms)
        bits = np.asarray(mgr.class_bits, dtype=bool)
        weights = np.int64(1) << np.arange(len(self.atoms), dtype=np.int64)
        keys = bits.astype(np.int64) @ weights if self.atoms else np.zeros(bits.shape[0], dtype=np.int64)
        self.class_of = {int(k): g for g, k in enumerate(keys.tolist())}
        if len(self.class_of) != bits.shape[0]:
            raise CertificateError("the manager's guard classes are not distinct")

    def classes(self, S: np.ndarray) -> np.ndarray:
        """Guard class of every row (-1: a valuation the compiled manager has no class for)."""
        key = np.zeros(S.shape[0], dtype=np.int64)
        for k, (ci, vals) in enumerate(self.atoms):
            a = self.comps[ci]
            if vals is None:
                hit = np.asarray(a.marked, dtype=bool)
            else:
                hit = np.zeros(a.n_states, dtype=bool)
                hit[list(vals)] = True
            key |= hit[S[:, ci]].astype(np.int64) << np.int64(k)
        u, inv = np.unique(key, return_inverse=True)
        cls = np.array([self.class_of.get(int(x), -1) for x in u.tolist()], dtype=np.int64)
        return cls[inv.reshape(-1)]

    def successors(self, S: np.ndarray, M: np.ndarray, live: np.ndarray, index: "_RowIndex", deadline=None):
        """``(src row, event, dst row)`` of every transition out of the ``live`` rows of ``(S, M)``.

        ``dst`` is the successor's row in ``index`` (the rows of ``S`` and
        ``M``), -1 when it is not among them; computed event by event.

        Raises CertificateError when a state's guard valuation has no class or
        a table entry is not a manager state.
        """
        mgr = self.mgr
        cls0 = self.classes(S)
        if (cls0[live] < 0).any():
            r = int(np.flatnonzero(live & (cls0 < 0))[0])
            raise CertificateError(f"row {r}: its automaton states have a guard valuation the manager was not "
                                   "compiled for")
        out_src, out_ev, out_dst = [], [], []
        for j, e in enumerate(self.events):
            on_time(deadline)
            ok = live.copy()
            T = S.copy()
            for c, a in enumerate(self.comps):
                if not a.has_event(e.name):
                    continue
                nxt = np.asarray(a.delta)[S[:, c], a.event_index(e.name)]
                ok &= nxt >= 0
                T[:, c] = np.where(nxt >= 0, nxt, S[:, c])
            if e.controllable:
                ok &= np.asarray(mgr.select)[M, j, np.maximum(cls0, 0)].astype(bool)
            r = np.flatnonzero(ok)
            if not r.size:
                continue
            T = T[r]
            c1 = self.classes(T)
            if (c1 < 0).any():
                raise CertificateError(f"a successor by '{e.name}' has a guard valuation the manager was not compiled for")
            m2 = np.asarray(mgr.next)[M[r], j, c1].astype(np.int64)
            if (m2 == -1).any():
                raise CertificateError(f"the manager has no update for '{e.name}' in some state of the invariant")
            if (m2 <= -2).any():  # choices of the generic plan: one successor per member
                src, mm = [], []
                for i in range(r.size):
                    v = int(m2[i])
                    members = (v,) if v >= 0 else mgr.choices_of(-2 - v)
                    for w in members:
                        src.append(i)
                        mm.append(int(w))
                src = np.array(src, dtype=np.int64)
                r, T, m2 = r[src], T[src], np.array(mm, dtype=np.int64)
            out_src.append(r)
            out_ev.append(np.full(r.size, j, dtype=np.int64))
            out_dst.append(index.find(np.concatenate([T, m2.reshape(-1, 1)], axis=1)))
        if not out_src:
            z = np.empty(0, dtype=np.int64)
            return z, z, z
        return np.concatenate(out_src), np.concatenate(out_ev), np.concatenate(out_dst)


class _RowIndex:
    """The rows of a table, found by value: column groups as mixed-radix numbers (each under 62 bits),
    renumbered densely against the table's own values group by group (a queried value the table does
    not have is absent at once).

    ``sizes``: the number of values of every column.
    """

    def __init__(self, A: np.ndarray, sizes):
        self.steps = []
        n = A.shape[0]
        key = np.zeros(n, dtype=np.int64)
        c = 0
        while c < A.shape[1]:
            cols, width = [], 1
            while c < A.shape[1] and width * max(int(sizes[c]), 1) < (1 << 62):
                cols.append(c)
                width *= max(int(sizes[c]), 1)
                c += 1
            mult = np.ones(len(cols), dtype=np.int64)
            for i in range(len(cols) - 2, -1, -1):
                mult[i] = mult[i + 1] * max(int(sizes[cols[i + 1]]), 1)
            part = A[:, cols] @ mult
            vp = np.unique(part)
            comb = key * max(vp.size, 1) + np.searchsorted(vp, part)
            vc = np.unique(comb)
            key = np.searchsorted(vc, comb)
            self.steps.append((cols, mult, vp, vc))
        self.first = np.full(max(int(key.max()) + 1 if n else 0, 1), -1, dtype=np.int64)
        self.first[key[::-1]] = np.arange(n, dtype=np.int64)[::-1]

    def find(self, B: np.ndarray) -> np.ndarray:
        """Index of every row of ``B`` in the table (the first, if listed twice); -1 where absent."""
        ok = np.ones(B.shape[0], dtype=bool)
        key = np.zeros(B.shape[0], dtype=np.int64)
        for cols, mult, vp, vc in self.steps:
            part = B[:, cols] @ mult
            pid = np.minimum(np.searchsorted(vp, part), max(vp.size - 1, 0))
            ok &= vp[pid] == part if vp.size else False
            comb = key * max(vp.size, 1) + pid
            cid = np.minimum(np.searchsorted(vc, comb), max(vc.size - 1, 0))
            ok &= vc[cid] == comb if vc.size else False
            key = cid
        return np.where(ok, self.first[np.minimum(key, self.first.size - 1)], -1)


def _lookup(rows: np.ndarray, M: np.ndarray, qrows: np.ndarray, qM: np.ndarray, sizes) -> np.ndarray:
    """Index in ``(rows, M)`` of every ``(qrows, qM)`` (the first, if a row is listed twice); -1 where absent.

    ``sizes``: the number of values of every column (the manager's last).
    """
    A = np.concatenate([rows, M.reshape(-1, 1)], axis=1)
    B = np.concatenate([qrows, qM.reshape(-1, 1)], axis=1)
    return _RowIndex(A, sizes).find(B)


def rebuild_generic(oc: OpenCertificate):
    """The generic joint system a certificate names, rebuilt from its hashed files: ``(cl, plan, manager)``.

    Records the model, policy and environment checks in ``oc.checks``;
    returns the failed :class:`~verifier.sat.certificate.Validation` instead
    when a file is not the certified one or the supervisors differ.  Shared
    by the checker of explicit invariants (:func:`validate_generic`) and that
    of the SAT engine's clause invariants (:func:`verifier.mission.certificate.validate_joint`).

    Raises
    ------
    CertificateError
        The certificate does not describe a generic joint system that can be rebuilt.
    """
    from ..errors import VerifierError
    from ..formats.policy import load_policy
    from .generic import GenericManager, build_generic_plan
    from .system import build_closed_loop

    if oc.model is None:
        return oc.done(False, "the model file is not the one the certificate was made for")
    cert, path, mdl, checks, done = oc.cert, oc.path, oc.model, oc.checks, oc.done
    checks.append(Check("model", True, f"{oc.where} (SHA-256 {oc.sha256[:16]}...)"))
    prop, joint = cert["property"], cert.get("joint")
    if not isinstance(joint, dict) or joint.get("mission") != "any":
        raise CertificateError(f"{path}: a mission-generic certificate needs 'joint' (mission \"any\")")
    options = _options(joint.get("mission_class"), path)
    pol_path, _ = hashed_file(joint.get("policy"), "policy", path, checks)
    if pol_path is None:
        return done(False, "the policy file is not the one the certificate was made for")
    env_automata, plants, specs, why = joint_components(joint, prop, mdl, path, checks)
    if why is not None:
        return done(False, why)
    try:
        if joint.get("supervisors") == "local":
            from ..explicit.modular import local_modular_synthesis

            sups = [loc.supervisor for loc in local_modular_synthesis(plants, specs)]
        else:
            sups = specs
        on_time(oc.deadline)
        cl = build_closed_loop(plants, sups, environment=env_automata)
        on_time(oc.deadline)
        plan = build_generic_plan(options)
        mgr = GenericManager(load_policy(pol_path), plan, cl)
    except (VerifierError, KeyError, ValueError) as exc:
        if isinstance(exc, CertificateError):
            raise
        raise CertificateError(f"{path}: cannot rebuild the generic joint system: {exc}") from None
    if list(cl.names[cl.n_plants:]) != list(prop["specs"]):
        checks.append(Check("model", False, "the supervisors differ from the certificate's"))
        return done(False, "the supervisors do not match")
    return cl, plan, mgr


def validate_generic(oc: OpenCertificate | str | Path, *, model=None, solver=None):
    """Check a mission-generic certificate independently of the search (model, policy, environment hashes included)."""
    from ..errors import VerifierError
    from ..formats.policy import MANAGER_VARIABLES
    from ..model.predicate import Bound, Variable, parse_predicate

    if not isinstance(oc, OpenCertificate):
        oc = open_certificate(oc, model=model, solver=solver)
    oc.backend = "explicit"  # no SAT solver: the checker enumerates the invariant's transitions itself
    cert, path = oc.cert, oc.path
    prop, joint, sec = cert["property"], cert.get("joint"), cert.get("states")
    kind = prop["kind"]
    if kind not in GENERIC_CERT_KINDS:
        raise CertificateError(f"{path}: a '{kind}' property has no mission-generic certificate")
    if not isinstance(joint, dict) or joint.get("mission") != "any" or not isinstance(sec, dict):
        raise CertificateError(f"{path}: a mission-generic certificate needs 'joint' (mission \"any\") and 'states'")
    rebuilt = rebuild_generic(oc)
    if not isinstance(rebuilt, tuple):
        return rebuilt
    cl, plan, mgr = rebuilt
    checks, done = oc.checks, oc.done
    # -- the states
    comps = sec.get("components")
    if comps != list(cl.names) + ["manager"]:
        checks.append(Check("states", False, "the rows are not over the components of the rebuilt joint system"))
        return done(False, "the states are not of this joint system")
    values = sec.get("values")
    count = sec.get("count")
    if (not isinstance(values, list) or len(values) != len(comps) or not isinstance(count, int)
            or isinstance(count, bool) or not 0 < count <= MAX_STATES
            or not all(isinstance(v, list) and all(isinstance(x, str) for x in v) for v in values)):
        raise CertificateError(f"{path}: 'states' needs 'values' (one list of names per component) and 'count' "
                               f"(1..{MAX_STATES:,})")
    maps = []
    for c, a in enumerate(cl.components):
        idx = []
        for name in values[c]:
            try:
                idx.append(a.state_index(name))
            except KeyError:
                checks.append(Check("states", False, f"'{a.name}' has no state '{name}'"))
                return done(False, "a row names an unknown state")
        maps.append(np.array(idx, dtype=np.int64))
    mnames = {"|".join(str(x) for x in st): m for m, st in enumerate(mgr.states)}
    midx = []
    for name in values[-1]:
        if name not in mnames:
            checks.append(Check("states", False, f"no manager state '{name}'"))
            return done(False, "a row names an unknown manager state")
        midx.append(mnames[name])
    maps.append(np.array(midx, dtype=np.int64))
    raw = decode_array(sec.get("rows"), (count, len(comps)), "rows")
    for c in range(len(comps)):
        if raw.size and (raw[:, c].min() < 0 or raw[:, c].max() >= maps[c].size):
            checks.append(Check("states", False, f"a row's entry for '{comps[c]}' is out of range"))
            return done(False, "a row is malformed")
    S = np.stack([maps[c][raw[:, c]] for c in range(len(comps) - 1)], axis=1) if raw.size else raw[:, :-1]
    M = maps[-1][raw[:, -1]]
    n = S.shape[0]
    sizes = [a.n_states for a in cl.components] + [mgr.n_states]
    index = _RowIndex(np.concatenate([S, M.reshape(-1, 1)], axis=1), sizes)
    first = index.find(np.concatenate([S, M.reshape(-1, 1)], axis=1))
    if (first != np.arange(n)).any():
        checks.append(Check("states", False, "a state is listed twice"))
        return done(False, "the states are malformed")
    checks.append(Check("states", True, f"{n:,} joint states"))
    # -- events: the consecution relation and the allowed ones
    names = cl.event_names
    ctrl = np.array([e.controllable for e in cl.events], dtype=bool)

    def globs(key):
        v = joint.get(key, [])
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise CertificateError(f"{path}: 'joint.{key}' must be a list of globs")
        return np.array([any(fnmatch.fnmatchcase(e, p) for p in v) for e in names], dtype=bool) & ~ctrl

    every = np.ones(len(names), dtype=bool)
    via = joint.get("via")
    if kind == "nominal-completion":
        allowed = ctrl | globs("assume")
        start = joint.get("from")
        if start not in ("initial", "reachable"):
            raise CertificateError(f"{path}: 'joint.from' must be 'initial' or 'reachable'")
        closure = allowed if start == "initial" else every
    else:
        if via not in ("nominal", "any"):
            raise CertificateError(f"{path}: 'joint.via' must be 'nominal' or 'any'")
        allowed = every if via == "any" else ctrl | globs("nominal")
        closure = every if kind == "mission-nonblocking" else allowed
    # -- init
    init = np.array([a.initial for a in cl.components], dtype=np.int64)
    at0 = int(index.find(np.concatenate([init, [0]]).reshape(1, -1))[0])
    checks.append(Check("init", bool(at0 >= 0), "the initial joint state is in the invariant" if at0 >= 0
                        else "the initial joint state is not in the invariant"))
    if at0 < 0:
        return done(False, "the invariant does not contain the initial state")
    # -- consecution
    live = ~np.asarray(mgr.is_goal, dtype=bool)[M]
    stepper = _Stepper(cl, mgr, plan)
    src, ev, dst = stepper.successors(S, M, live, index, oc.deadline)
    inside = closure[ev]
    missing = inside & (dst < 0)
    if missing.any():
        k = int(np.flatnonzero(missing)[0])
        row = ", ".join(f"{a.name}={a.states[int(q)]}" for a, q in zip(cl.components, S[src[k]]))
        checks.append(Check("consecution", False, f"the successor by '{names[ev[k]]}' of the state ({row}; manager "
                            f"{values[-1][int(raw[src[k], -1])]}) is not in the invariant"))
        return done(False, "the invariant is not inductive")
    checks.append(Check("consecution", True, f"{int(inside.sum()):,} transitions stay in the invariant"))
    # -- the property
    if kind == "no-stall":
        ok, msg = _no_stall(cl, mgr, plan, S, M, joint, path)
    else:
        text = prop.get("predicate")
        if not isinstance(text, str):
            raise CertificateError(f"{path}: a {kind} certificate needs a predicate")
        variables = {a.name: Variable(c, tuple(a.states), np.asarray(a.marked, dtype=bool))
                     for c, a in enumerate(cl.components)}
        mv_cols = []
        base = len(cl.components)
        for i, var in enumerate(v for v in MANAGER_VARIABLES if v in mgr.variables):
            vals = list(mgr.variables[var])
            col = np.empty(mgr.n_states, dtype=np.int64)
            for m in range(mgr.n_states):
                x = mgr.variables_of(m)[var]
                if x not in vals:
                    vals.append(x)
                col[m] = vals.index(x)
            variables[var] = Variable(base + i, tuple(vals))
            mv_cols.append(col[M])
        try:
            bound = Bound(text, parse_predicate(text), variables)
        except (VerifierError, TypeError) as exc:
            raise CertificateError(f"{path}: predicate: {exc}") from None
        holds = bound.rows(np.concatenate([S] + [c.reshape(-1, 1) for c in mv_cols], axis=1))
        if kind == "mission-invariant":
            ok = bool(holds.all())
            msg = "the predicate holds in every state" if ok else f"the predicate is false in {int((~holds).sum()):,} state(s)"
        elif kind == "mission-reachable":  # the goal proved unreachable from the initial state
            ok = not bool(holds.any())
            msg = ("the goal is false in every state: no mission of the class reaches it" if ok
                   else f"the goal holds in {int(holds.sum()):,} state(s) of the invariant")
        else:
            ok, msg = _liveness(sec, n, holds, src, ev, dst, allowed, ctrl, kind, stepper, M)
    checks.append(Check("property", ok, msg))
    return done(ok, "every obligation holds" if ok else "the invariant does not imply the property")


def _no_stall(cl, mgr, plan, S, M, joint, path):
    waits = joint.get("wait_for", [])
    if not isinstance(waits, list) or not all(isinstance(x, str) for x in waits):
        raise CertificateError(f"{path}: 'joint.wait_for' must be a list of globs")
    waiting = [any(fnmatch.fnmatchcase(a.name, p) for p in waits) for a in cl.components]
    nxt = np.full(mgr.n_states, -1, dtype=np.int64)
    for m, (mode, _s, pos, _t, goal) in enumerate(mgr.states):
        if mgr.modes[mode].follows_plan and not goal and 0 <= pos < plan.end and plan.controllable[pos]:
            nxt[m] = cl.event_names.index(plan.events[pos])
    ne = nxt[M]
    stalled = np.zeros(S.shape[0], dtype=bool)
    for j in np.unique(ne[ne >= 0]).tolist():
        name = cl.event_names[j]
        rows = ne == j
        for c, a in enumerate(cl.components):
            if waiting[c] or not a.has_event(name):
                continue
            stalled |= rows & (np.asarray(a.delta)[S[:, c], a.event_index(name)] < 0)
    k = int(stalled.sum())
    return (not k), ("no state of the invariant stalls" if not k else f"{k:,} state(s) of the invariant stall")


def _liveness(sec, n, goal, src, ev, dst, allowed, ctrl, kind, stepper, M):
    rank = decode_array(sec.get("rank"), (n,), "rank")
    if (rank < 0).any():
        return False, f"{int((rank < 0).sum()):,} state(s) without a rank (no path to a goal)"
    if (~goal[rank == 0]).any():
        return False, "a state of rank 0 is not a goal"
    ok_e = allowed[ev] & (dst >= 0)
    best = np.full(n, np.iinfo(np.int64).max, dtype=np.int64)
    np.minimum.at(best, src[ok_e], rank[dst[ok_e]])
    bad = (rank > 0) & ~(best < rank)
    if bad.any():
        return False, f"{int(bad.sum()):,} state(s) whose allowed successors have no smaller rank"
    msg = f"a goal is reachable from every state with allowed events (ranks up to {int(rank.max())})"
    if kind == "mission-nonblocking":
        return True, msg
    order = decode_array(sec.get("order"), (n,), "order")
    mgr, plan = stepper.mgr, stepper.plan
    names = stepper.cl.event_names
    adv = np.zeros((mgr.n_states, len(names)), dtype=bool)
    for m, (mode, _s, pos, _t, g) in enumerate(mgr.states):
        if not g and mgr.modes[mode].follows_plan and 0 <= pos < plan.end and plan.keys[pos][1] is None:
            adv[m, names.index(plan.events[pos])] = True
    e = ok_e & ~adv[M[src], ev]
    e &= ~goal[src] & ~goal[np.maximum(dst, 0)]
    s, d = src[e], dst[e]
    if ((order[s] < 0) | (order[d] < 0)).any():
        return False, "a state outside the goal has no order"
    grow = order[d] > order[s]
    flat_ctrl = ctrl[ev[e]] & (order[d] >= order[s])
    if grow.any() or flat_ctrl.any():
        return False, ("the order grows along an allowed edge" if grow.any()
                       else "the order does not fall along a manager edge: a cycle with a manager event may exist")
    return True, msg + "; no cycle outside the goal has a manager event (the order falls along every manager edge)"


# ------------------------------------------------------------------------------------------- the producer's help


def goal_ranks(graph, targets: np.ndarray, allowed: np.ndarray, region: np.ndarray) -> np.ndarray:
    """Per joint state of ``graph``: the fewest allowed steps inside ``region`` to a ``targets`` state (-1: none)."""
    rank = np.full(graph.n_states, -1, dtype=np.int64)
    frontier = np.flatnonzero(targets & region)
    rank[frontier] = 0
    indptr, items = graph.reverse
    d = 0
    while frontier.size:
        st = indptr[frontier]
        cnt = indptr[frontier + 1] - st
        if not int(cnt.sum()):
            break
        off = np.arange(int(cnt.sum()), dtype=np.int64) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        eids = items[np.repeat(st, cnt) + off]
        eids = eids[allowed[graph.ev[eids]]]
        pre = graph.src[eids].astype(np.int64)
        pre = np.unique(pre[(rank[pre] < 0) & region[pre]])
        d += 1
        rank[pre] = d
        frontier = pre
    return rank


def cycle_order(graph, edges: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """A numbering of ``nodes`` that does not grow along ``edges`` (ids) and falls between their strongly connected components.

    -1 outside ``nodes``.  Every edge of ``edges`` must join two ``nodes``.
    """
    import scipy.sparse as sparse
    from scipy.sparse.csgraph import connected_components

    n = graph.n_states
    src, dst = graph.src[edges].astype(np.int64), graph.dst[edges].astype(np.int64)
    mat = sparse.csr_matrix((np.ones(edges.size, dtype=np.int8), (src, dst)), shape=(n, n))
    k, lab = connected_components(mat, directed=True, connection="strong")
    a, b = lab[src], lab[dst]
    cross = a != b
    pairs = np.unique(np.stack([a[cross], b[cross]], axis=1), axis=0) if cross.any() else np.empty((0, 2), np.int64)
    outdeg = np.bincount(pairs[:, 0], minlength=k) if pairs.size else np.zeros(k, dtype=np.int64)
    rev = sparse.csr_matrix((np.ones(pairs.shape[0], dtype=np.int8), (pairs[:, 1], pairs[:, 0])), shape=(k, k))
    indptr, preds = rev.indptr, rev.indices
    number = np.full(k, -1, dtype=np.int64)
    ready = list(np.flatnonzero(outdeg == 0).tolist())
    nxt = 0
    while ready:
        c = ready.pop()
        number[c] = nxt
        nxt += 1
        for p in preds[indptr[c]:indptr[c + 1]].tolist():
            outdeg[p] -= 1
            if outdeg[p] == 0:
                ready.append(p)
    out = np.where(nodes, number[lab], -1)
    return out
