"""Certificates of passes with the battery and the replanner, and their independent checker (issue 16).

Design note
-----------
Idea
    A pass of ``energy-safe``, ``replan-feasible``, ``mission-invariant``,
    ``mission-nonblocking``, ``nominal-completion`` or ``no-stall`` with a
    ``battery`` (:mod:`verifier.checks.mission_replan`) rests on the
    explicit search of the joint system with battery and replanning
    (:func:`verifier.mission.replan.explore_replan`: numpy tables of energy
    drops, whereabouts codes, precomputed replanner decisions, one compiled
    manager per plan variant).  Its certificate is an *explicit inductive
    invariant*: the set ``Inv`` of joint states the search reached, written
    in the state space of the reference simulator with the battery
    (:class:`verifier.mission.energy_replay.EnergySimulator`: automaton
    states, the simulator's manager state -- mode, stage, plan cursor, saved
    task and cursor, goal --, the plan flown, the whereabouts and the battery
    counter ``[low, high]`` in levels).  The checker (:func:`validate_replan`)
    rebuilds that simulator from the files alone and checks:

    * ``init``: the simulator's initial state is in ``Inv``;
    * ``consecution``: every successor of every state of ``Inv``, by every
      event, as the simulator computes it (its own battery counter, monitor,
      whereabouts and replanner calls), is in ``Inv`` -- by the allowed events
      only where the check reads the part reachable with them
      (``nominal-completion`` from ``initial``: the manager's and the
      ``assume`` events; ``no-stall`` with ``via = "nominal"``);
    * ``property``, per kind (the kinds' bad states as the simulator's own
      counterexample confirmation defines them):

      - ``mission-reachable`` (a *fail*: the goal unreachable): ``Inv`` is the
        region the allowed events reach (closed under the manager's and,
        with ``via = "nominal"``, the nominal events), and the goal (the
        certificate's predicate) is false in every state of it; a pass of
        this kind is its witness (:mod:`verifier.checks.mission_replan`),
        not a certificate;

      - ``energy-safe``: no state of ``Inv`` has an exhausted battery, and in
        none before a goal is the counter's lower bound below the energy home
        from the farthest point of the whereabouts (upper figure) plus the
        reserve;
      - ``mission-invariant``: the predicate holds in every state of ``Inv``;
      - ``replan-feasible``: a *rank* ``r`` per state; every state entered by
        a change of plan has ``r >= 0``; ``r = 0`` only where the plan's end
        is reached (goal ``plan``); and every state with ``r > 0`` has a
        successor by a manager or nominal event (the nominal globs of the
        certificate, bound to the check by the audit), in the same plan, with
        a smaller rank (so the plan chosen can be flown to its end with no
        further replan);
      - ``mission-nonblocking``: a rank per state, ``r >= 0`` everywhere,
        ``r = 0`` only where the goal (the certificate's predicate, evaluated
        by the simulator) holds, and every state with ``r > 0`` has a
        successor by an allowed event (the manager's and, with ``via =
        "nominal"``, the nominal ones; with ``via = "any"`` every one) with a
        smaller rank: from every reachable state a goal is reachable;
      - ``nominal-completion``: the rank as above over the manager's and the
        ``assume`` events, and an *order* on the states outside the goal that
        does not grow along an allowed edge between two of them and falls
        along every manager edge among them: no cycle outside the goal has a
        manager event (the battery kind has no exception for a plan's
        advance, unlike the generic one);
      - ``no-stall``: in no state of ``Inv`` that is alive, before a goal and
        in a mode that follows the plan is the plan's next controllable event
        (the simulator's cursor) disabled by an automaton outside
        ``wait_for``.

    Since ``Inv`` contains the initial state and is closed under the
    simulator's successors, it contains every state the simulator can reach;
    the property checked on ``Inv`` holds for all of them.  The proof is thus
    of the *simulator's* semantics, which the tests of
    :mod:`verifier.mission.energy_replay` compare with the search's.

    The file format is that of the other certificates
    (:mod:`verifier.sat.certificate`: ``format: verifier-certificate``,
    version 1) with ``proof.kind = "states"``, no clauses, a ``joint`` section
    naming the policy, mission, consumption (and environment) files with
    their SHA-256, the plan order, the supervisors, the nominal events (and,
    for ``replan-feasible``, ``allowed``: the uncontrollable events the ranks
    use) and a ``battery`` table (charge, resolution, tolerance, margin,
    replanning, monitor), the check's ``via``, ``wait_for`` (no-stall),
    ``assume`` and ``from`` (nominal-completion), and a ``states`` section: the
    columns (every automaton, ``manager``, ``plan``, ``whereabouts``, ``low``,
    ``high``), per value column the names the rows index, and the rows (and
    ranks and order) as
    zlib-compressed base64 of little-endian int32 arrays
    (:func:`verifier.mission.generic_certificate.encode_array`).

Producing it
    The search's states are mapped to the simulator's by replaying the
    search's breadth-first tree: the state of a search state is the
    simulator's successor of its parent's by the same event with the same
    plan and battery (:func:`replan_certificate`; only the region the check
    read and its ancestors when the region is smaller).  A state the simulator
    does not produce is an internal error, never a certificate.  The ranks
    and the order of the liveness kinds are computed on the simulator's
    states, from the search's edges taken to them (:func:`live_functions`:
    fewest allowed steps to a goal; the strongly connected components of the
    allowed edges outside the goal in topological order); a state without a
    rank or a manager edge on such a cycle is an internal error too.

What the checker trusts, what is its own
    It trusts the model, policy, mission, environment and consumption readers,
    the automata, the predicate parser, the local modular synthesis (for
    ``supervisors = "local"``), the planner (the replanner the vehicle runs)
    and the task list of a plan, and the reference simulator.  It shares
    nothing with :mod:`verifier.mission.replan`, :mod:`verifier.mission.energy`,
    the compiled managers or the closed loop's tables.

Speed
    The checker groups the rows by their battery-free part (automata,
    manager, plan, whereabouts: one mixed-radix integer key per row, no
    sort of the whole table) and builds one simulator state per part; it
    visits the rows part by part, so the simulator's memo of the
    battery-free successors (:meth:`EnergySimulator.successors`) serves
    every battery of a part.  What reads no battery (the goal, the
    predicate, a stall, the energy home) is evaluated once per part.  The
    486,708 states of ``T-III-energy-safe-monitor`` verify in about 27 s
    user CPU and 450 MB (it did not finish in 40 minutes before).

Limitations
    The certificate is as large as the invariant.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..sat.certificate import (
    FORMAT,
    VERSION,
    CertificateError,
    Check,
    OpenCertificate,
    on_time,
    open_certificate,
)
from .generic_certificate import decode_array, encode_array, file_entry, hashed_file, joint_components
from .setup import option_path

__all__ = ["REPLAN_CERT_KINDS", "REPLAN_FAIL_CERT_KINDS", "LIVE_KINDS", "replan_certificate", "live_functions", "simulator_states", "state_key",
           "state_of_key", "validate_replan"]

#: The kinds with a battery whose passes carry a certificate.
REPLAN_CERT_KINDS = ("energy-safe", "replan-feasible", "mission-invariant", "mission-nonblocking",
                     "nominal-completion", "no-stall")

#: The kinds with a battery whose *fails* carry a certificate: ``mission-reachable`` (the goal proved unreachable:
#: the states reachable with the allowed events, closed under them, none a goal).
REPLAN_FAIL_CERT_KINDS = ("mission-reachable",)

#: The liveness kinds among them (ranks; nominal-completion an order too).
LIVE_KINDS = ("mission-nonblocking", "nominal-completion")

#: Most states a certificate may list.
MAX_STATES = 2_000_000

#: The columns after the automata.
_EXTRA = ("manager", "plan", "whereabouts", "low", "high")




def _tuple(v):
    """JSON lists back to the simulator's tuples (cursors are nested tuples)."""
    return tuple(_tuple(x) for x in v) if isinstance(v, list) else v


def state_key(st) -> str:
    """The simulator's manager state (everything of a SimState but the automata) as text."""
    return json.dumps([st.mode, st.stage, st.cursor, st.saved_task, st.saved_cursor, st.goal], separators=(",", ":"))


def _manager_of(text: str) -> tuple:
    """``(mode, stage, cursor, saved task, saved cursor, goal)`` of a :func:`state_key` ``text``."""
    try:
        mode, stage, cursor, saved_task, saved_cursor, goal = json.loads(text)
    except (ValueError, TypeError) as exc:
        raise CertificateError(f"manager state {text[:60]!r} is not one ({exc})") from None
    if not isinstance(mode, str) or not isinstance(stage, int) or not (goal is None or isinstance(goal, str)):
        raise CertificateError(f"manager state {text[:60]!r} is not one")
    return mode, stage, _tuple(cursor), saved_task, _tuple(saved_cursor), goal


def state_of_key(q, text: str):
    """The :class:`~verifier.mission.simulator.SimState` of automaton states ``q`` and :func:`state_key` ``text``."""
    from .simulator import SimState

    return SimState(tuple(q), *_manager_of(text))


def _where_text(w: tuple) -> str:
    return w[0] if len(w) == 1 else f"{w[0]}:{w[1]}"


def _where_of(text: str) -> tuple:
    if text in ("launch", "home"):
        return (text,)
    kind, _, t = text.partition(":")
    if kind not in ("on", "end") or not t.isdigit():
        raise CertificateError(f"whereabouts {text[:40]!r} is not one")
    return (kind, int(t))


def _order_text(order) -> str:
    return ",".join(str(p) for p in order)


def _order_of(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise CertificateError(f"plan {text[:40]!r} is not a phase order") from None


def simulator_states(system, g, es, need=None) -> list:
    """The reference simulator's state of every state of the search's graph ``g`` (its breadth-first tree replayed).

    ``need`` (bool per state of ``g``): map only those states (and their
    ancestors in the tree); the others are None.

    Raises
    ------
    MissionError
        A state of the search the simulator does not produce (an internal error).
    """
    from ..errors import MissionError
    from .energy_replay import DEAD, HOME, LAUNCH
    from .replan import Whereabouts

    names = system.cl.event_names
    sim_names = es.base.names
    cols = [system.cl.names.index(n) for n in sim_names]
    home = system.home()

    def where(v, w):
        if w == Whereabouts.LAUNCH:
            return LAUNCH
        if w == home:
            return HOME
        return ("end" if (w - 1) % 2 == 1 else "on", (w - 1) // 2)

    out = [None] * g.n_states
    out[0] = es.initial()
    parent, pev = g.parent, g.pevent
    if need is None:
        todo = range(1, g.n_states)
    else:  # the states asked for and their ancestors (a parent's id is smaller than its child's)
        mark = np.array(need, dtype=bool, copy=True)
        frontier = np.flatnonzero(mark)
        while frontier.size:
            up = np.asarray(parent, dtype=np.int64)[frontier]
            up = np.unique(up[up >= 0])
            frontier = up[~mark[up]]
            mark[frontier] = True
        todo = np.flatnonzero(mark[1:]).astype(np.int64) + 1
        todo = todo.tolist()
    for s in todo:
        p = int(parent[s])
        x = out[p]
        if x is None or p >= s:
            raise MissionError(f"certificate: the search's state {s} has no earlier parent")
        v = system.variants[int(g.state_k[s])]
        lo, hi = int(g.state_l[s]), int(g.state_u[s])
        want_q = tuple(int(system.cl.local[int(g.state_cl[s]), c]) for c in cols)
        want_w = where(v, int(g.state_w[s]))
        hit = None
        for y in es.after(x, names[int(pev[s])]):
            yl = DEAD if y.dead else y.low
            yh = DEAD if y.dead else y.high
            if y.order == tuple(v.order) and yl == lo and yh == hi:
                hit = y
                break
        if hit is None or hit.sim.q != want_q or hit.where != want_w:
            raise MissionError(f"certificate: the reference simulator does not produce the search's state {s} "
                               f"(by '{names[int(pev[s])]}' from state {p})")
        out[s] = hit
    return out


def replan_certificate(spec, setup, system, g, es, *, predicate=None, nominal=(), allowed=None, rank=None,
                       region=None, live=None, joint_extra=None) -> dict:
    """The certificate of a pass with a battery (see the module note).

    ``es``: the reference simulator of the check
    (:func:`verifier.checks.mission_replan.battery_simulator`); ``rank`` (per
    state of ``g``, -1 where none) for ``replan-feasible``, with ``allowed``
    the uncontrollable events its ranks use.  ``region`` (bool per state of
    ``g``, default all): the states of the invariant.  ``live`` for the
    liveness kinds: ``{"goal": bool per state of g, "allowed": bool per event,
    "order": bool}``; the ranks (and, with ``order``, the order) are computed
    here on the simulator's states (:func:`live_functions`).  ``joint_extra``:
    the check's options the checker reads (``via``, ``wait_for``, ``assume``,
    ``from``).

    Raises
    ------
    MissionError
        The simulator does not produce a state of the search, or the ranks or
        order cannot be built on its states (an internal error: never a
        certificate).
    """
    from ..formats.io import load_model
    from .setup import option_list

    cl = setup.cl
    xs = simulator_states(system, g, es, need=region)
    sel = range(g.n_states) if region is None else np.flatnonzero(region).tolist()
    index: dict = {}
    for s in sel:
        index.setdefault(xs[s], s)
    keep = np.array(sorted(index.values()), dtype=np.int64)
    order = None
    if rank is not None:  # two search states with one simulator state: the smaller rank
        rank = np.asarray(rank, dtype=np.int64)
        best = {}
        for s in sel:
            x, r = xs[s], int(rank[s])
            if r >= 0 and (x not in best or r < best[x]):
                best[x] = r
        rank = np.array([best.get(xs[s], -1) for s in keep.tolist()], dtype=np.int64)
    elif live is not None:
        rank, order = live_functions(g, xs, keep, sel, live["goal"], live["allowed"], cl.controllable,
                                     with_order=live.get("order", False))
    names = list(es.base.names)
    values = [list(a.states) for a in es.base.automata]
    tables: list[dict] = [{} for _ in range(3)]
    rows = np.zeros((keep.size, len(names) + len(_EXTRA)), dtype=np.int64)
    for i, s in enumerate(keep.tolist()):
        x = xs[s]
        rows[i, :len(names)] = x.sim.q
        for j, text in enumerate((state_key(x.sim), _order_text(x.order), _where_text(x.where))):
            rows[i, len(names) + j] = tables[j].setdefault(text, len(tables[j]))
        rows[i, -2], rows[i, -1] = x.low, x.high
    values += [list(t) for t in tables]
    specs_used = [a.name for a in cl.components[cl.n_plants:]]
    if setup.files.get("supervisors") == "local":
        mdl = load_model(spec.model)
        specs_used = [a.name for a in mdl.plants_and_specs(None, option_list(spec, "specs"))[1]]
    e = system.energy
    joint = {
        "policy": file_entry(option_path(spec, "policy")),
        "mission": file_entry(option_path(spec, "mission")),
        "order": _order_text(system.initial_order),
        "supervisors": setup.files["supervisors"],
        "specifications": specs_used,
        "via": "any",
        "nominal": list(nominal),
        "wait_for": [],
        "consumption": file_entry(option_path(spec, "consumption")),
        "battery": {"battery": e.battery,
                    "resolution": e.resolution, "tolerance": e.tolerance, "margin": system.margin,
                    "replanning": system.replanning, "monitor": system.monitor},
    }
    if allowed is not None:
        joint["allowed"] = list(allowed)
    joint.update(joint_extra or {})
    if cl.n_env:
        env = setup.environment
        joint["environment"] = {**file_entry(env.path), "name": env.name, "automata": list(cl.environment_names)}
    sec = {
        "components": names + list(_EXTRA),
        "values": values,
        "count": int(keep.size),
        "rows": encode_array(rows),
        "rank": None if rank is None else encode_array(rank),
        "order": None if order is None else encode_array(order),
        "encoding": "zlib-compressed base64 of little-endian int32; rows: count x len(components); an automaton's, "
                    "manager, plan and whereabouts entry is an index into that column's values (the manager: "
                    "[mode, stage, cursor, saved task, saved cursor, goal] of the reference simulator; the plan: "
                    "phase order), low and high the battery counter in levels (-1: exhausted); rank, order: one "
                    "entry per row (-1: none)",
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
        "proof": {"kind": "states", "k": 1, "simple_path": False, "lemmas": 0, "states": int(keep.size)},
        "encoding": {"states": "an explicit inductive invariant of the joint system with battery and replanning, "
                               "in the reference simulator's states (verifier.mission.replan_certificate)"},
        "engine": {"name": "explicit", "method": "bfs"},
        "clauses": [],
        "states": sec,
    }


class _Quotient:
    """The edges between the simulator's states (rows), as :func:`goal_ranks` and :func:`cycle_order` read a graph."""

    def __init__(self, n: int, src: np.ndarray, dst: np.ndarray, ev: np.ndarray):
        self.n_states, self.src, self.dst, self.ev = n, src, dst, ev
        by_dst = np.argsort(dst, kind="stable").astype(np.int64)
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(dst, minlength=n), out=indptr[1:])
        self.reverse = (indptr, by_dst)


def live_functions(g, xs, keep, sel, goal, allowed, ctrl, *, with_order=False):
    """The ranks (and the order) of a liveness certificate, on the simulator's states ``xs[keep]``.

    ``goal`` (per state of ``g``), ``allowed`` and ``ctrl`` (per event); the
    edges of ``g`` between two states of ``sel`` are taken to the rows their
    simulator states have.  Rank: fewest allowed steps to a goal row; order
    (``with_order``): a numbering of the rows outside the goal that does not
    grow along an allowed edge between two of them and falls along a manager
    one.

    Raises
    ------
    MissionError
        A row without a rank, or a manager edge on a cycle outside the goal
        (the check should not have passed: an internal error).
    """
    from ..errors import MissionError
    from .generic_certificate import cycle_order, goal_ranks

    n = int(keep.size)
    row = {xs[s]: i for i, s in enumerate(keep.tolist())}
    ids = np.full(g.n_states, -1, dtype=np.int64)
    for s in sel:
        ids[s] = row[xs[s]]
    src, dst = ids[np.asarray(g.src, dtype=np.int64)], ids[np.asarray(g.dst, dtype=np.int64)]
    ev = np.asarray(g.ev, dtype=np.int64)
    e = np.asarray(allowed, dtype=bool)[ev] & (src >= 0) & (dst >= 0)
    trip = np.unique(np.stack([src[e], dst[e], ev[e]], axis=1), axis=0) if e.any() else np.empty((0, 3), np.int64)
    q = _Quotient(n, trip[:, 0], trip[:, 1], trip[:, 2])
    goal_rows = np.asarray(goal, dtype=bool)[keep]
    everything = np.ones(n, dtype=bool)
    rank = goal_ranks(q, goal_rows, np.ones(len(allowed), dtype=bool), everything)
    if (rank < 0).any():
        raise MissionError(f"certificate: {int((rank < 0).sum()):,} simulator state(s) reach no goal")
    if not with_order:
        return rank, None
    nodes = ~goal_rows
    inner = np.flatnonzero(nodes[q.src] & nodes[q.dst])
    order = cycle_order(q, inner, nodes)
    s_o, d_o = order[q.src[inner]], order[q.dst[inner]]
    c = np.asarray(ctrl, dtype=bool)[q.ev[inner]]
    if (d_o > s_o).any() or (c & (d_o >= s_o)).any():
        raise MissionError("certificate: a manager edge lies on a cycle outside the goal of the simulator's states")
    return rank, order


# ------------------------------------------------------------------------------------------- the checker






def _parts(cols: np.ndarray, sizes: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """``(first, part)``: the rows of ``cols`` grouped by equal entries -- per group its first row, per row its group.

    The columns are folded into one integer key (mixed radix, ``sizes`` the
    columns' ranges), renumbered densely before it could overflow: a few 1-D
    arrays instead of the sort of the whole table ``np.unique(axis=0)`` makes.
    """
    key = np.zeros(cols.shape[0], dtype=np.int64)
    top = 1
    for c, size in enumerate(sizes):
        size = max(int(size), 1)
        if top * size >= 1 << 62:
            _, key = np.unique(key, return_inverse=True)
            key = key.reshape(-1).astype(np.int64)
            top = int(key.max()) + 1
        key = key * size + cols[:, c]
        top *= size
    _, first, part = np.unique(key, return_index=True, return_inverse=True)
    return first, part.reshape(-1)


def _number(bat: dict, key: str, path) -> float:
    v = bat.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise CertificateError(f"{path}: 'joint.battery.{key}' must be a number")
    return float(v)


def _flag(bat: dict, key: str, path) -> bool:
    v = bat.get(key)
    if not isinstance(v, bool):
        raise CertificateError(f"{path}: 'joint.battery.{key}' must be true or false")
    return v


def validate_replan(oc: OpenCertificate | str | Path, *, model=None, solver=None):
    """Check a certificate of a pass with a battery with the reference simulator alone (file hashes included)."""
    from ..errors import VerifierError
    from ..formats.mission import read_mission
    from ..formats.policy import load_policy
    from .energy_replay import DEAD, EnergySimulator
    from .plan_events import plan_tasks
    from .planner import parse_consumption
    from .simulator import Simulator

    if not isinstance(oc, OpenCertificate):
        oc = open_certificate(oc, model=model, solver=solver)
    if oc.model is None:
        return oc.done(False, "the model file is not the one the certificate was made for")
    oc.backend = "explicit"  # no SAT solver: the reference simulator steps every state of the invariant
    cert, path, mdl, checks, done = oc.cert, oc.path, oc.model, oc.checks, oc.done
    checks.append(Check("model", True, f"{oc.where} (SHA-256 {oc.sha256[:16]}...)"))
    prop, joint, sec = cert["property"], cert.get("joint"), cert.get("states")
    kind = prop["kind"]
    if kind not in REPLAN_CERT_KINDS + REPLAN_FAIL_CERT_KINDS:
        raise CertificateError(f"{path}: a '{kind}' property with a battery has no certificate")
    if cert["proof"].get("kind") != "states":
        raise CertificateError(f"{path}: a certificate with a battery is a 'states' proof")
    if not isinstance(joint, dict) or not isinstance(joint.get("battery"), dict) or not isinstance(sec, dict):
        raise CertificateError(f"{path}: a certificate with a battery needs 'joint' (with 'battery') and 'states'")
    bat = joint["battery"]
    # -- the files
    found = {}
    for key, entry in (("policy", joint.get("policy")), ("mission", joint.get("mission")),
                       ("consumption", joint.get("consumption"))):
        p, data = hashed_file(entry, key, path, checks)
        if p is None:
            return done(False, f"the {key} file is not the one the certificate was made for")
        found[key] = (p, data)
    env_automata, plants, specs, why = joint_components(joint, prop, mdl, path, checks)
    if why is not None:
        return done(False, why)
    nominal = joint.get("nominal", [])
    order = _order_of(str(joint.get("order", "")))
    margin = bat.get("margin")
    if margin not in ("nominal", "upper"):
        raise CertificateError(f"{path}: 'joint.battery.margin' must be 'nominal' or 'upper'")
    try:
        if joint.get("supervisors") == "local":
            from ..explicit.modular import local_modular_synthesis

            sups = [loc.supervisor for loc in local_modular_synthesis(plants, specs)]
        else:
            sups = specs
        on_time(oc.deadline)
        policy = load_policy(found["policy"][0])
        mission = read_mission(found["mission"][0])
        consumption = parse_consumption(found["consumption"][1].decode("utf-8"), source=found["consumption"][0])
        base = Simulator(plants, sups, policy, plan_tasks(mission, order), nominal=nominal, mission=mission,
                         environment=env_automata)
        es = EnergySimulator(base, mission, order, battery=_number(bat, "battery", path),
                             resolution=_number(bat, "resolution", path), tolerance=_number(bat, "tolerance", path),
                             consumption=consumption, margin=margin, replanning=_flag(bat, "replanning", path),
                             monitor=_flag(bat, "monitor", path))
    except (VerifierError, KeyError, ValueError, UnicodeDecodeError) as exc:
        if isinstance(exc, CertificateError):
            raise
        raise CertificateError(f"{path}: cannot rebuild the reference simulator: {exc}") from None
    if [a.name for a in sups] != list(prop["specs"]):
        checks.append(Check("model", False, "the supervisors differ from the certificate's"))
        return done(False, "the supervisors do not match")
    # -- the states
    names = list(base.names)
    comps = sec.get("components")
    if comps != names + list(_EXTRA):
        checks.append(Check("states", False, "the rows are not over the automata of the rebuilt simulator"))
        return done(False, "the states are not of this system")
    values, count = sec.get("values"), sec.get("count")
    nv = len(names) + 3
    if (not isinstance(values, list) or len(values) != nv or not isinstance(count, int) or isinstance(count, bool)
            or not 0 < count <= MAX_STATES
            or not all(isinstance(v, list) and all(isinstance(x, str) for x in v) for v in values)):
        raise CertificateError(f"{path}: 'states' needs 'values' (one list of names per column but low and high) "
                               f"and 'count' (1..{MAX_STATES:,})")
    maps = []
    for c, a in enumerate(base.automata):
        try:
            maps.append(np.array([a.state_index(n) for n in values[c]], dtype=np.int64))
        except KeyError as exc:
            checks.append(Check("states", False, f"'{a.name}' has no state {exc}"))
            return done(False, "a row names an unknown state")
    n_a = len(names)
    keys = [_manager_of(t) for t in values[n_a]]
    orders, wheres = [_order_of(t) for t in values[n_a + 1]], [_where_of(t) for t in values[n_a + 2]]
    raw = decode_array(sec.get("rows"), (count, len(comps)), "rows", wide=False)
    for c in range(nv):
        if raw[:, c].min() < 0 or raw[:, c].max() >= len(values[c]):
            checks.append(Check("states", False, f"a row's entry for '{comps[c]}' is out of range"))
            return done(False, "a row is malformed")
    low, high = raw[:, -2].astype(np.int64), raw[:, -1].astype(np.int64)
    bad = np.flatnonzero(((low == DEAD) != (high == DEAD)) | (low < DEAD) | ((low != DEAD) & (high < low)))
    if bad.size:
        i = int(bad[0])
        checks.append(Check("states", False, f"row {i}: the battery [{int(low[i])}, {int(high[i])}] is not a counter"))
        return done(False, "a row is malformed")
    from .energy_replay import BatteryState
    from .simulator import SimState

    # the rows without their battery: one simulator state per distinct part (built once, from its first row)
    firsts, core_of = _parts(raw[:, :nv], [len(v) for v in values])
    cores = []
    for r in firsts.tolist():
        row = raw[r].tolist()
        q = tuple(int(maps[c][row[c]]) for c in range(n_a))
        cores.append((SimState(q, *keys[row[n_a]]), orders[row[n_a + 1]], wheres[row[n_a + 2]]))
    listed: dict = {}
    for i, (c, lo, hi) in enumerate(zip(core_of.tolist(), low.tolist(), high.tolist())):
        if i % 4096 == 0:
            on_time(oc.deadline)
        core = cores[c]
        x = BatteryState(core[0], core[1], core[2], lo, hi)
        if x in listed:
            checks.append(Check("states", False, f"row {i}: a state is listed twice"))
            return done(False, "the states are malformed")
        listed[x] = i
    states = list(listed)
    n = len(states)
    checks.append(Check("states", True, f"{n:,} joint states"))
    # -- the events: those the invariant is closed under (None: every one), those the ranks use
    closure, live_allowed, waits = _relations(kind, joint, es, path)
    # -- init
    x0 = es.initial()
    if x0 not in listed:
        checks.append(Check("init", False, "the initial joint state is not in the invariant"))
        return done(False, "the invariant does not contain the initial state")
    checks.append(Check("init", True, "the initial joint state is in the invariant"))

    def text(x):
        try:
            f = es.fields_of(x)
        except (VerifierError, KeyError, ValueError, TypeError, IndexError, AttributeError):
            return repr(x)[:200]
        return ", ".join(f"{k}={v}" for k, v in f.items())

    # -- consecution (and the edges the ranks need: per row, its successors as (event, row))
    keep_edges = kind == "replan-feasible" or kind in LIVE_KINDS
    succ: list = [None] * n if keep_edges else []
    n_edges = 0
    # the rows in the order of their battery-free part: the simulator's memo of the battery-free successors
    # (EnergySimulator._moves) is then read back for every row of a part, whatever its size
    for k, i in enumerate(np.argsort(core_of, kind="stable").tolist()):
        if k % 1024 == 0:
            on_time(oc.deadline)
        x = states[i]
        try:
            out = es.successors(x, closure)
        except (VerifierError, KeyError, ValueError, TypeError, IndexError, AttributeError) as exc:  # a malformed row
            checks.append(Check("consecution", False, f"the simulator cannot step the state ({text(x)}): {exc}"))
            return done(False, "the invariant is not inductive")
        ids = []
        for e, y in out:
            j = listed.get(y)
            if j is None:
                checks.append(Check("consecution", False, f"the successor by '{e}' of the state ({text(x)}) is not "
                                    f"in the invariant: ({text(y)})"))
                return done(False, "the invariant is not inductive")
            ids.append((e, j))
        n_edges += len(out)
        if keep_edges:
            succ[i] = ids
    checks.append(Check("consecution", True, f"{n_edges:,} transitions stay in the invariant"))
    # -- the property (what reads no battery is evaluated once per battery-free part)
    part_states = [states[i] for i in firsts.tolist()]
    if kind == "energy-safe":
        ok, msg = _energy(es, states, part_states, core_of, low, low == DEAD, text)
    elif kind == "mission-invariant":
        pred = prop.get("predicate")
        if not isinstance(pred, str):
            raise CertificateError(f"{path}: a mission-invariant certificate needs a predicate")
        try:
            holds = np.array([_holds(es, pred, x) for x in part_states], dtype=bool)[core_of]
        except VerifierError as exc:
            raise CertificateError(f"{path}: predicate: {exc}") from None
        bad = np.flatnonzero(~holds)
        ok = not bad.size
        msg = "the predicate holds in every state" if ok else \
            f"the predicate is false in {bad.size:,} state(s), e.g. ({text(states[int(bad[0])])})"
    elif kind == "mission-reachable":  # the goal unreachable: false in every state reached with the allowed events
        pred = prop.get("predicate")
        if not isinstance(pred, str):
            raise CertificateError(f"{path}: a mission-reachable certificate needs its goal as the predicate")
        try:
            goal = np.array([_holds(es, pred, x) for x in part_states], dtype=bool)[core_of]
        except VerifierError as exc:
            raise CertificateError(f"{path}: goal: {exc}") from None
        hit = np.flatnonzero(goal)
        ok = not hit.size
        msg = (f"the goal '{pred}' is false in every state reachable with the allowed events: it is unreachable" if ok
               else f"the goal holds in {hit.size:,} state(s) of the invariant, e.g. ({text(states[int(hit[0])])})")
    elif kind == "no-stall":
        ok, msg = _no_stall(es, states, part_states, core_of, waits, text)
    elif kind in LIVE_KINDS:
        pred = prop.get("predicate")
        if not isinstance(pred, str):
            raise CertificateError(f"{path}: a {kind} certificate needs its goal as the predicate")
        try:
            goal = np.array([_holds(es, pred, x) for x in part_states], dtype=bool)[core_of].tolist()
        except VerifierError as exc:
            raise CertificateError(f"{path}: goal: {exc}") from None
        ok, msg = _live(es, kind, sec, states, succ, goal, live_allowed, text)
    else:
        ok, msg = _feasible(es, sec, states, succ, joint, text)
    checks.append(Check("property", ok, msg))
    return done(ok, "every obligation holds" if ok else "the invariant does not imply the property")


def _globs(joint: dict, key: str, path) -> list[str]:
    v = joint.get(key, [])
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise CertificateError(f"{path}: 'joint.{key}' must be a list of globs")
    return v


def _relations(kind: str, joint: dict, es, path):
    """``(closure, allowed, wait_for)``: the uncontrollable events the invariant is closed under (None: every
    one), those the ranks may use (None: no ranks), and the automata a stall may wait for.

    Read from the certificate's ``via``, ``assume``, ``from`` and ``wait_for``
    (bound to the check by the audit) against the rebuilt simulator's events.
    """
    import fnmatch

    every = frozenset(es.base.uncontrollable)
    if kind == "nominal-completion":
        assume = _globs(joint, "assume", path)
        allowed = frozenset(e for e in every if any(fnmatch.fnmatchcase(e, p) for p in assume))
        start = joint.get("from")
        if start not in ("initial", "reachable"):
            raise CertificateError(f"{path}: 'joint.from' must be 'initial' or 'reachable'")
        return (allowed if start == "initial" else None), allowed, ()
    if kind == "mission-reachable":  # closed under the events a path to the goal may use
        via = joint.get("via")
        if via not in ("nominal", "any"):
            raise CertificateError(f"{path}: 'joint.via' must be 'nominal' or 'any'")
        return (None if via == "any" else es.base.nominal), None, ()
    if kind in ("mission-nonblocking", "no-stall"):
        via = joint.get("via")
        if via not in ("nominal", "any"):
            raise CertificateError(f"{path}: 'joint.via' must be 'nominal' or 'any'")
        allowed = every if via == "any" else es.base.nominal
        if kind == "mission-nonblocking":  # from every reachable state: closed under every event
            return None, allowed, ()
        return (None if via == "any" else allowed), None, tuple(_globs(joint, "wait_for", path))
    return None, None, ()


def _holds(es, text: str, x) -> bool:
    v = es.sim(x.order)
    return v.holds(text, x.sim.q, v.manager_variables(x.sim))


def _no_stall(es, states, part_states, core_of, waits, text) -> tuple[bool, str]:
    """In no live state in the plan mode is the plan's next controllable event disabled (but by a waited-for one).

    The stall reads no battery but its exhaustion: it is found per battery-free part, then on its live rows.
    """
    import fnmatch

    stalls = {}
    for c, x in enumerate(part_states):
        if x.sim.goal is not None or not es.follows[x.sim.mode]:
            continue
        v = es.sim(x.order)
        r = v.ref(x.sim.cursor)
        if r is None or not r[1]:
            continue
        dis = [a for a in v.disablers(x.sim.q, r[0]) if not any(fnmatch.fnmatchcase(a, p) for p in waits)]
        if dis:
            stalls[c] = (r[0], dis)
    bad = [i for i, c in enumerate(core_of.tolist()) if c in stalls and not states[i].dead]
    if bad:
        x = states[bad[0]]
        e, dis = stalls[int(core_of[bad[0]])]
        return False, f"{len(bad):,} state(s) of the invariant stall, e.g. '{e}' disabled by {', '.join(dis)} in ({text(x)})"
    return True, "no state of the invariant stalls (the plan's next controllable event is enabled in every one)"


def _live(es, kind, sec, states, succ, goal, allowed, text) -> tuple[bool, str]:
    """Ranks down to the goal along allowed edges; for nominal-completion an order that falls along manager edges.

    ``succ``: per row, its successors as ``(event, row)``.
    """
    n = len(states)
    rank = decode_array(sec.get("rank"), (n,), "rank").tolist()
    kind_of = es.base.kind
    for i in range(n):
        r = rank[i]
        if r < 0:
            return False, f"a state has no rank: no way to a goal is shown from ({text(states[i])})"
        if r == 0:
            if not goal[i]:
                return False, f"a state of rank 0 is not a goal ({text(states[i])})"
            continue
        if not any((kind_of[e] or e in allowed) and rank[j] < r for e, j in succ[i]):
            return False, f"no allowed successor has a smaller rank than ({text(states[i])})"
    msg = f"a goal is reachable from every state with allowed events (ranks up to {max(rank) if rank else 0})"
    if kind == "mission-nonblocking":
        return True, msg
    order = decode_array(sec.get("order"), (n,), "order").tolist()
    for i in range(n):
        if goal[i]:
            continue
        o = order[i]
        if o < 0:
            return False, f"a state outside the goal has no order ({text(states[i])})"
        for e, j in succ[i]:
            if goal[j] or not (kind_of[e] or e in allowed):
                continue
            if order[j] > o:
                return False, f"the order grows along '{e}' from ({text(states[i])})"
            if kind_of[e] and order[j] >= o:
                return False, (f"the order does not fall along the manager event '{e}' from ({text(states[i])}): a "
                               "cycle with a manager event may exist")
    return True, msg + "; no cycle outside the goal has a manager event (the order falls along every manager edge)"


def _energy(es, states, part_states, core_of, low, dead, text) -> tuple[bool, str]:
    """No exhausted battery; before a goal, the lower bound covers the way home (upper figure) plus the reserve.

    The level needed is computed once per battery-free part (``ceil(need / r)``: ``a r < need`` exactly when ``a``
    is below it), then compared with every row's lower bound.
    """
    import math

    need = np.zeros(len(part_states), dtype=np.float64)
    level = np.full(len(part_states), np.iinfo(np.int64).min, dtype=np.int64)  # a goal needs nothing
    for c, x in enumerate(part_states):
        if x.sim.goal is None:
            need[c] = es.home_energy(x.where, es.sim(x.order).tasks) * (1 + es.tol) + es.consumption.reserve
            level[c] = math.ceil(need[c] / es.r - 1e-9)
    short = ~dead & (low < level[core_of])
    bad = np.flatnonzero(dead | short)
    if bad.size:
        i = int(bad[0])
        why = "the battery may be exhausted" if dead[i] else \
            f"the battery may be as low as {int(low[i]) * es.r:g}, below the {need[core_of[i]]:.3f} needed"
        return False, f"{bad.size:,} state(s) without the energy to return, e.g. ({text(states[i])}): {why}"
    return True, "in every state the battery covers the way home and the reserve (no exhausted battery)"


def _feasible(es, sec, states, succ, joint, text) -> tuple[bool, str]:
    """Every state entered by a change of plan has a rank; ranks fall along same-plan allowed edges to the plan's end.

    ``succ``: per row, its successors as ``(event, row)``.
    """
    rank = decode_array(sec.get("rank"), (len(states),), "rank").tolist()
    # the events the ranks may use: the manager's and the nominal ones, as the rebuilt simulator reads the
    # certificate's nominal globs (the audit binds those to the check); 'joint.allowed' must name the same
    allowed = es.base.nominal
    named = joint.get("allowed")
    if not isinstance(named, list) or frozenset(named) != allowed:
        return False, f"'joint.allowed' {named!r} is not the nominal events {sorted(allowed)}"
    kind_of = es.base.kind
    chosen = 0
    for i, x in enumerate(states):
        for e, j in succ[i]:
            if states[j].order != x.order:
                chosen += 1
                if rank[j] < 0:
                    return False, f"the plan chosen by '{e}' from ({text(x)}) has no rank: no way to its end is shown"
    for i, x in enumerate(states):
        r = rank[i]
        if r < 0:
            continue
        if r == 0:
            if x.sim.goal != "plan":
                return False, f"a state of rank 0 does not end its plan ({text(x)})"
            continue
        if not any((kind_of[e] or e in allowed) and states[j].order == x.order and 0 <= rank[j] < r
                   for e, j in succ[i]):
            return False, f"no allowed successor in the same plan has a smaller rank than ({text(x)})"
    return True, (f"every plan chosen ({chosen:,} choices) can be flown to its end with manager and nominal events "
                  f"(ranks up to {max(rank) if rank else 0})")
