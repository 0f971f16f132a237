"""The BDD engine behind the common interface: ``check(problem, bounds) -> Result``.

Idea
----
Symbolic fixpoints over the encoding of :mod:`verifier.bdd.encoding` (CUDD
through ``dd.cudd``), as in McMillan's symbolic model checking and the BDD
engines of Supremica and CIF:

* the reachable and coreachable states are computed by *saturation*
  (:func:`saturate`; Ciardo, Luettgen and Siminiceanu 2001): the components
  are levels in variable order, an event belongs to the highest level it
  touches, and the cofactors of a set below a level are closed under the
  events of the lower levels before the events of that level fire, memoised
  by BDD node.  On pipelines, where chaining needs a sweep per stage a token
  crosses, this is 15-50 times faster (``tline_20``: 10 s instead of 150 s
  forward, 1.3 s instead of 64 s backward; dining philosophers of 20:
  0.6 s and 0.8 s instead of 20 s and 33 s).  *Chaining* (:func:`chain`:
  each event's image applied to the set grown so far, events in causal
  order; Roig, Cortadella and Pastor 1995) and breadth-first search
  (:func:`bfs`) compute the same sets and stay available (``fixpoint=``);
  the property tests compare the three;
* evidence comes from breadth-first *layers*, computed only when the fixpoint
  says a bad set ``Bad`` is reachable, and only up to the first layer ``d``
  that meets it: pick a state of ``layer_d & Bad``, then for ``i = d .. 1`` an
  event ``e`` and a state of ``layer_{i-1} & Pre_e(state)``.  The trace has
  the shortest length ``d`` and is replayed by :mod:`verifier.model.trace`
  like every other engine's;
* ``nonblocking``: the states that reach a marked state
  (``mu Z. (Marked & Reach) | (Reach & Pre(Z))``) and the blocking states
  ``Reach & ~Z`` -- deadlocks and livelocks alike, which the SAT engine
  cannot decide;
* ``controllable``: ``Bad`` = states where every plant that has an
  uncontrollable event enables it and some specification that has it disables
  it; ``invariant``: ``Bad = ~P`` for the predicate compiled to a BDD;
  ``deadlock``: unmarked states where no event is enabled; ``reachable``: the
  target; ``inclusion``: states where an event of the property side is
  enabled by the system side and disabled by the property side;
* a PASS is a fixpoint (:attr:`~verifier.result.ProofKind.FIXPOINT`); the
  figures are exact (``counted``): states ``|Reach|`` and transitions
  ``sum_e |Reach & guard_e|`` (automata are deterministic, so an enabled
  event is one transition), counted with Python integers
  (:meth:`Encoding.count_many`).

Bounds
------
The deadline and the memory guard of :class:`~verifier.problem.Bounds` are
checked between image computations (one event's image is not interrupted);
``max_states`` bounds the reachable states found so far (CUDD's double count,
once a sweep or layer); ``max_nodes`` (default: from the memory left, 64
bytes a node) bounds CUDD's live nodes, checked once a sweep or layer and at
most every 0.5 s between images; an allocation CUDD refuses (a ``NULL``
node) ends the run too: all give UNKNOWN with the reason, never FAIL.
``depth`` (a SAT bound) does not apply.

Limitations
-----------
No dynamic reordering by default (see :mod:`verifier.bdd.encoding`).
Saturation here fires each event by one CUDD relational product on a
cofactor (a function of the levels at and below the event's top), not by
Ciardo's level-by-level recursive firing, which needs the relation split by
level (the relations are partitioned by event); the memo holds every
saturated cofactor until the fixpoint ends (peak nodes 2-3 times
chaining's on the transfer lines).  With ``stop_early`` (``until``) the
saturated set is computed whole: saturation has no intermediate global set
to stop at, and the counts are then complete.  A counterexample deep in a
huge state space costs one BFS layer per step (dining philosophers of 20:
20 layers, about 7 s of the run).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

from ..errors import LimitReached
from ..model.predicate import bind
from ..problem import Bounds, Problem, ProblemKind
from ..resources import Progress, available_bytes
from ..result import Counterexample, Proof, ProofKind, Result, Step, Trace, Verdict
from .encoding import Encoding

__all__ = ["check", "KINDS", "FIXPOINT", "Stopped", "Run", "chain", "reachable_states", "bfs_layers", "coreachable",
           "shortest_trace", "uncontrollable_states"]

KINDS = frozenset(ProblemKind)
#: fixpoint strategies of reachability and coreachability (:func:`reachable_states`, :func:`coreachable`)
FIXPOINTS = ("saturation", "chaining", "bfs")
FIXPOINT = Proof(ProofKind.FIXPOINT)
#: bytes a live CUDD node costs, tables and caches included (estimate for the node budget)
BYTES_PER_NODE = 64


class Stopped(LimitReached):
    """A bound was reached; ``str(exc)`` is the reason."""


class Run:
    """The bounds of one run, checked between image computations."""

    def __init__(self, enc: Encoding, bounds: Bounds, progress=None, max_nodes: int | None = None,
                 fixpoint: str = "saturation", limits=None):
        if fixpoint not in FIXPOINTS:
            raise ValueError(f"unknown fixpoint strategy '{fixpoint}' (known: {', '.join(FIXPOINTS)})")
        self.enc = enc
        self.fixpoint = fixpoint
        self.bounds = bounds
        self.limits = bounds.limits() if limits is None else limits
        self.progress = progress
        self.t0 = time.monotonic()
        if max_nodes is None:
            budget = bounds.memory_bytes
            if budget is None:
                avail = available_bytes()
                budget = None if avail is None else max(avail - self.limits.memory_reserve, 64 << 20)
            max_nodes = None if budget is None else budget // BYTES_PER_NODE
        self.max_nodes = max_nodes
        self._last = 0.0

    def check(self) -> None:
        """Raise :class:`Stopped` if the deadline or the memory guard is reached."""
        d = self.limits.deadline
        if d is not None and time.monotonic() > d:
            raise Stopped("time limit reached")
        now = time.monotonic()
        if now - self._last > 0.5:  # the node count costs about a millisecond
            self._last = now
            why = self.limits.exceeded(0)
            if why:
                raise Stopped(why)
            if self.max_nodes is not None and self.enc.node_count() > self.max_nodes:
                raise Stopped(f"BDD node limit reached ({self.max_nodes:,} nodes)")

    def layer(self, phase: str, reach, depth: int, frontier) -> None:
        """Once a layer or sweep: the bounds, the node and state limits, a progress report."""
        self.check()
        if self.max_nodes is not None and self.enc.node_count() > self.max_nodes:
            raise Stopped(f"BDD node limit reached ({self.max_nodes:,} nodes)")
        ms = self.bounds.max_states
        if ms is not None or self.progress is not None:
            n = self.approx(reach)
            if ms is not None and n > ms:
                raise Stopped(f"state limit reached ({ms:,} states)")
            if self.progress is not None:
                self.progress(Progress(phase, n, 0, depth, self.approx(frontier), time.monotonic() - self.t0))

    def approx(self, s) -> int:
        """CUDD's (double) count of a state set: for bounds and progress, never for results."""
        nv = len(self.enc.current)
        return int(self.enc.bdd.count(s, nvars=nv)) if nv else int(s != self.enc.false)


def _post(enc: Encoding, run: Run, s):
    out = enc.false
    for ev in enc.events:
        if not ev.never:
            out |= enc.image(s, ev)
            run.check()
    return out


def chain(enc: Encoding, run: Run, start, step, within, phase: str, *, until=None, events=None):
    """Chaining (Roig, Cortadella and Pastor 1995): apply each event's step to the set grown so far.

    One sweep applies every event once, in order; the fixpoint is reached when
    a sweep adds nothing.  Chaining reaches the fixpoint in far fewer sweeps
    than breadth-first search takes layers (the AGV model: 22 sweeps instead
    of 181 layers, 26 s down to 1 s) because an event fires on the states
    the events before it just added.  With ``until``, stop after the first
    sweep whose set meets it; with ``events``, apply only those.

    Returns
    -------
    (set, sweeps, complete)
    """
    s = start if within is None else start & within
    sweeps = 0
    while True:
        if until is not None and s & until != enc.false:
            return s, sweeps, False
        old = s
        for ev in enc.events if events is None else events:
            if ev.never:
                continue
            new = step(s, ev)
            if within is not None:
                new &= within
            s |= new
            run.check()
        sweeps += 1
        run.layer(phase, s, sweeps, s)
        if s == old:
            return s, sweeps, True


def bfs(enc: Encoding, run: Run, start, step, within, phase: str, *, until=None, events=None):
    """Breadth-first fixpoint: each iteration applies every event to the set of the previous one.

    The textbook ``mu Z. start | Img(Z)``, one layer an iteration; kept as the
    reference the other strategies are tested against.  Returns ``(set, layers, complete)``.
    """
    s = start if within is None else start & within
    layers = 0
    evs = [ev for ev in (enc.events if events is None else events) if not ev.never]
    while True:
        if until is not None and s & until != enc.false:
            return s, layers, False
        new = enc.false
        for ev in evs:
            new |= step(s, ev)
            run.check()
        if within is not None:
            new &= within
        nxt = s | new
        layers += 1
        run.layer(phase, nxt, layers, new)
        if nxt == s:
            return s, layers, True
        s = nxt


def saturate(enc: Encoding, run: Run, start, step, within, phase: str, *, events=None):
    """Saturation (Ciardo, Luettgen and Siminiceanu 2001) on the component levels of the encoding.

    Levels are the components in variable order (position ``0`` on top);
    the *top* of an event is the highest level among its participants.  An
    event whose top is ``k`` neither reads nor writes the components above
    ``k``, so on the cofactor of a set by a value of the components above
    ``k`` (a function of the levels ``>= k``) it acts on that cofactor alone.
    ``sat(p, k)`` is the least set containing ``p`` (a function of the levels
    ``>= k``) closed under the events whose top is ``>= k``:

    1. split ``p`` by the value ``v`` of level ``k`` and saturate every
       cofactor ``p|v`` at ``k + 1`` (the events below ``k`` leave level
       ``k`` unchanged, so closing each cofactor closes the whole);
    2. fire the events of top ``k`` on the result; the new states are split
       and saturated below in turn and added; repeat until no event of top
       ``k`` adds a state.

    The result is closed under every event of top ``>= k``: under those of
    top ``k`` by the loop of step 2, under the lower ones because every
    cofactor is a union of saturated sets and a union of sets closed under a
    relation is closed under it (``Img(A | B) = Img(A) | Img(B)``).  It holds
    only states reached from ``p`` by such events.  So ``sat(start, 0)`` is
    exactly the least fixpoint ``mu Z. start | Img(Z)`` that breadth-first
    search and chaining compute (the property tests compare the three on
    random automata); only the order of the images differs.  With
    ``within``, every image is intersected with the cofactor of ``within``
    at the same prefix: the least fixpoint inside ``within``, as
    :func:`chain`.

    Saturated cofactors are memoised by node (and ``within``'s cofactor) and
    level, so a sub-BDD shared by many prefixes is saturated once: the
    transfer line ``tline_20`` (10^20 states) needs 67,000 images instead of
    117 sweeps of 102 (12,000 images, but on sets 10 times larger).  The
    images are CUDD's relational products on the cofactor, not Ciardo's
    level-by-level recursive firing (the relations are partitioned by event,
    not by level); the bounds are checked after every image.

    An event is not fired when ``q`` holds no state of its *domain* (the
    guard for images, the targets ``Img_e(true)`` for preimages) or when it
    was fired already on a subset ``last`` of ``q`` with ``q & dom_e <= last``:
    ``step_e(q) = step_e(q & dom_e)`` is then inside ``step_e(last)``, inside
    ``q``. Both skips are exact. On profisafe ``i4host_efa_block`` at
    MAXSEQNO = 8 they cut the images of the nonblocking check from 3.0 M to
    0.5 M (66 s to 18 s CPU).

    Returns
    -------
    (set, images, complete)
        ``complete`` is always true (saturation has no intermediate global set
        to stop at).
    """
    order = enc.order
    pos = {c: i for i, c in enumerate(order)}
    k_max = len(order)
    top: list[list] = [[] for _ in range(k_max)]
    for ev in enc.causal if events is None else events:
        if ev.never or not ev.participants:
            continue
        top[min(pos[c] for c in ev.participants)].append(ev)
    levels = [k for k in range(k_max) if top[k]]
    s0 = start if within is None else start & within
    if not levels:
        return s0, 0, True
    lowest = levels[-1]
    false = enc.false
    cubes = [[enc.cube(c, v) for v in range(1 << enc.bits[c])] for c in order]
    xs = [enc.x[c] for c in order]
    memo: dict = {}
    images = 0
    # An event is not fired when q holds no state of its *domain* (image: its guard; preimage:
    # its targets, the image of every state), or when it was fired already on a subset of q
    # holding every state of q in its domain: step_e(q) = step_e(q & dom_e) for these two
    # steps, so both skips are exact. For any other step only a repeat on the same set is skipped.
    domains: dict = {}

    def domain(ev):
        if step == enc.image:
            return ev.guard
        if step == enc.preimage:
            d = domains.get(ev.name)
            if d is None:
                d = domains[ev.name] = enc.image(enc.true, ev)
            return d
        return None

    def split(p, w, k):
        if not xs[k]:
            return sat(p, w, k + 1)
        out = false
        for cb in cubes[k]:
            ch = enc.and_exists(p, cb, xs[k])
            if ch == false:
                continue
            wch = None if w is None else enc.and_exists(w, cb, xs[k])
            out |= cb & sat(ch, wch, k + 1)
        return out

    def sat(p, w, k):
        nonlocal images
        if p == false or k > lowest:
            return p
        key = (int(p), 0 if w is None else int(w), k)
        hit = memo.get(key)
        if hit is not None:
            return hit[0]
        q = split(p, w, k)
        evs = top[k]
        fired = [None] * len(evs)  # per event, q when it was last fired (its image is in q since)
        changed = bool(evs)
        while changed:
            changed = False
            for i, ev in enumerate(evs):
                last = fired[i]
                if last is not None and last == q:
                    continue
                dom = domain(ev)
                if dom is not None:
                    qd = q & dom
                    if qd == false or (last is not None and qd <= last):
                        fired[i] = q
                        continue  # nothing new for it: step_e(q) = step_e(q & dom_e) <= step_e(last) <= q
                fired[i] = q
                img = step(q, ev)
                images += 1
                if w is not None:
                    img &= w
                new = img & ~q
                run.check()
                if new != false:
                    q |= split(new, w, k)
                    changed = True
            if k == 0:
                run.layer(phase, q, images, q)
        memo[key] = (q, p, w)  # p and w held: their node ids stay theirs while the memo lives
        return q

    import sys

    limit = sys.getrecursionlimit()
    need = 4 * k_max + 200
    if need > limit:
        sys.setrecursionlimit(need)
    try:
        out = sat(s0, within, 0)
    finally:
        if need > limit:
            sys.setrecursionlimit(limit)
        # sat and split refer to each other (a reference cycle holding the memo's BDDs until the
        # garbage collector runs, perhaps after the manager): break it now
        memo.clear()
        sat = split = None  # noqa: F841
    run.layer(phase, out, images, out)
    return out, images, True


def least_fixpoint(enc: Encoding, run: Run, start, step, within, phase: str, *, until=None, events=None):
    """The least fixpoint ``mu Z. (start & within) | (within & step(Z))`` by ``run.fixpoint``'s strategy.

    Saturation (:func:`saturate`, the default), chaining (:func:`chain`) or
    breadth-first search (:func:`bfs`): the same set; ``until`` stops
    chaining and breadth-first search early (saturation computes the whole set).
    Returns ``(set, iterations, complete)``: sweeps, layers, or images for saturation.
    """
    if run.fixpoint == "saturation":
        return saturate(enc, run, start, step, within, phase, events=events)
    if run.fixpoint == "bfs":
        return bfs(enc, run, start, step, within, phase, until=until, events=events)
    return chain(enc, run, start, step, within, phase, until=until, events=events)


def reachable_states(enc: Encoding, run: Run, *, within=None, until=None, phase: str = "forward"):
    """The states reachable from the initial state (inside ``within``), by :func:`least_fixpoint`.

    Returns ``(reach, iterations, complete)``.
    """
    return least_fixpoint(enc, run, enc.initial, enc.image, within, phase, until=until, events=enc.causal)


def bfs_layers(enc: Encoding, run: Run, target, *, within=None, phase: str = "counterexample"):
    """Breadth-first layers from the initial state up to the first layer that meets ``target``.

    ``target`` must be reachable (inside ``within``): the caller knows it from
    the fixpoint, so the search ends.
    """
    init = enc.initial if within is None else enc.initial & within
    layers = [init]
    reach = init
    frontier = init
    while frontier & target == enc.false:
        new = _post(enc, run, frontier) & ~reach
        if within is not None:
            new &= within
        if new == enc.false:  # pragma: no cover - the caller's fixpoint says target is reachable
            raise AssertionError("the target is not reachable")
        layers.append(new)
        reach |= new
        frontier = new
        run.layer(phase, reach, len(layers) - 1, frontier)
    return layers


def coreachable(enc: Encoding, run: Run, goal, within, phase: str = "coreachability"):
    """States of ``within`` that reach ``goal & within`` inside ``within`` (backward :func:`least_fixpoint`)."""
    return least_fixpoint(enc, run, goal, enc.preimage, within, phase, events=enc.causal[::-1])[0]


def shortest_trace(enc: Encoding, layers, bad) -> tuple[int, list[tuple[int, ...]], list[str]]:
    """The depth of the first layer meeting ``bad``, and a shortest run to a state of it.

    Returns
    -------
    (depth, states, events)
        ``states[0]`` is the initial state, ``states[-1]`` a state of ``bad``.
    """
    d = next(i for i, layer in enumerate(layers) if layer & bad != enc.false)
    s = enc.pick(layers[d] & bad)
    states, events = [s], []
    cur = enc.state(s)
    for i in range(d, 0, -1):
        for ev in enc.events:
            if ev.never:
                continue
            p = enc.preimage(cur, ev) & layers[i - 1]
            if p != enc.false:
                s = enc.pick(p)
                states.append(s)
                events.append(ev.name)
                cur = enc.state(s)
                break
        else:  # pragma: no cover - the layers are images of each other
            raise AssertionError(f"no predecessor in layer {i - 1}")
    states.reverse()
    events.reverse()
    return d, states, events


def _trace(enc: Encoding, states, events) -> Trace:
    comps = enc.components

    def names(s):
        return tuple(a.states[q] for a, q in zip(comps, s))

    steps = tuple(Step(e, names(s)) for e, s in zip(events, states[1:]))
    return Trace(tuple(a.name for a in comps), names(states[0]), steps)


def _figures(enc: Encoding, reach, *extra):
    """Exact (states, transitions, *counts of extra) of the reachable set."""
    live = [ev for ev in enc.events if not ev.never]
    counts = enc.count_many([reach] + [reach & ev.guard for ev in live] + list(extra))
    return counts[0], sum(counts[1:1 + len(live)]), counts[1 + len(live):]


def _enabled(enc: Encoding, s) -> list[str]:
    comps = enc.components
    out = []
    for ev in enc.events:
        if all(comps[c].step(s[c], ev.name) is not None for c in ev.participants):
            out.append(ev.name)
    return out


def _iterations(run: Run, n: int) -> dict:
    """The forward fixpoint's iteration count, named by its strategy (images, sweeps or layers)."""
    return {{"saturation": "images", "chaining": "sweeps", "bfs": "layers"}[run.fixpoint]: n}


def _details(enc: Encoding, run: Run, **kw):
    d = {"ordering": enc.ordering, "fixpoint": run.fixpoint, **enc.statistics(), **kw}
    d["seconds_bdd"] = round(time.monotonic() - run.t0, 3)
    return d


def _result(verdict, enc, run, reach, depth, *, cex=None, reason=None, counted=True, extra_counts=(), details=None,
            proof=None):
    states, transitions, extra = _figures(enc, reach, *extra_counts)
    r = Result(verdict, states, transitions, time.monotonic() - run.t0, cex, reason=reason,
               details=_details(enc, run, **(details or {})), engine="bdd", method="fixpoint", depth=depth,
               proof=proof, counted=counted)
    return r, extra


# -- the kinds ------------------------------------------------------------------------


def uncontrollable_states(enc: Encoding, n_plants: int):
    """States where every plant that has an uncontrollable event enables it and a specification that has it
    disables it (components ``< n_plants`` are the plants)."""
    bad = enc.false
    for ev in enc.events:
        if not ev.uncontrollable:
            continue
        specs = [g for c, g in zip(ev.participants, ev.local_guards) if c >= n_plants]
        if not specs:
            continue
        plant_ok = enc.true
        for c, g in zip(ev.participants, ev.local_guards):
            if c < n_plants:
                plant_ok &= g
        spec_ok = enc.true
        for g in specs:
            spec_ok &= g
        bad |= plant_ok & ~spec_ok
    return bad


def _language_bad(enc: Encoding, n_first: int):
    bad = enc.false
    for ev in enc.events:
        second = [g for c, g in zip(ev.participants, ev.local_guards) if c >= n_first]
        if not second:
            continue
        first_ok = enc.true
        for c, g in zip(ev.participants, ev.local_guards):
            if c < n_first:
                first_ok &= g
        second_ok = enc.true
        for g in second:
            second_ok &= g
        bad |= first_ok & ~second_ok
    return bad


def _nonblocking(enc, run, bounds):
    reach, sweeps, _ = reachable_states(enc, run)
    co = coreachable(enc, run, enc.marked, reach)
    blocking = reach & ~co
    marked = reach & enc.marked
    if blocking == enc.false:
        r, (n_marked,) = _result(Verdict.PASS, enc, run, reach, None, extra_counts=[marked], proof=FIXPOINT,
                                 details=_iterations(run, sweeps))
        return _with(r, marked_states=n_marked)
    layers = bfs_layers(enc, run, blocking)
    d, states, events = shortest_trace(enc, layers, blocking)
    trace = _trace(enc, states, events)
    final = states[-1]
    enabled = _enabled(enc, final)
    if not enabled:
        kind, msg = "deadlock", f"deadlock after {d} events: no event is enabled and the state is not marked"
    else:
        names = ", ".join(enabled[:8]) + (", ..." if len(enabled) > 8 else "")
        kind = "livelock"
        msg = (f"livelock after {d} events: events remain possible ({names}) "
               "but no marked state can be reached any more")
    unmarked = [a.name for a, q in zip(enc.components, final) if not a.marked[q]]
    r, (n_block, n_marked) = _result(Verdict.FAIL, enc, run, reach, d, extra_counts=[blocking, marked],
                                     details=_iterations(run, sweeps))
    cex = Counterexample(kind, trace, message=msg, extra={"blocking_states": n_block, "enabled": enabled,
                                                           "unmarked_components": unmarked})
    return _with(r, cex=cex, blocking_states=n_block, marked_states=n_marked)


def _with(r: Result, cex=None, reason=None, **details) -> Result:
    return replace(r, counterexample=cex if cex is not None else r.counterexample,
                   reason=reason if reason is not None else r.reason, details={**r.details, **details})


def _safety(enc, run, bounds, bad, make_cex, count_key):
    """Reachability of ``bad``: PASS at the fixpoint, FAIL with a shortest trace.

    The fixpoint is computed by :func:`least_fixpoint` (with ``stop_early``
    under chaining or BFS: up to the first iteration that meets ``bad``, counts
    partial; saturation computes the whole set); then, when ``bad`` is
    reachable, breadth-first layers up to the first that meets it give the
    shortest trace.
    """
    reach, sweeps, complete = reachable_states(enc, run, until=bad if bounds.stop_early else None)
    hit = reach & bad
    if hit == enc.false:
        r, _ = _result(Verdict.PASS, enc, run, reach, None, proof=FIXPOINT, details=_iterations(run, sweeps))
        return r
    layers = bfs_layers(enc, run, bad)
    d, states, events = shortest_trace(enc, layers, bad)
    cex = make_cex(_trace(enc, states, events), states[-1])
    r, (n_bad,) = _result(Verdict.FAIL, enc, run, reach, d, extra_counts=[hit], counted=complete,
                          details=_iterations(run, sweeps))
    if not complete:
        return _with(r, cex=cex, reason="counts are partial: stopped at the first counterexample")
    return _with(r, cex=cex, **{count_key: n_bad})


def _controllable(enc, run, bounds, n_plants):
    comps = enc.components
    bad = uncontrollable_states(enc, n_plants)

    def make(trace, s):
        for ev in enc.events:
            if not ev.uncontrollable:
                continue
            dis = [c for c in ev.participants if c >= n_plants and comps[c].step(s[c], ev.name) is None]
            ok = all(comps[c].step(s[c], ev.name) is not None for c in ev.participants if c < n_plants)
            if dis and ok:
                spec = comps[dis[0]]
                st = spec.states[s[dis[0]]]
                return Counterexample(
                    "uncontrollable", trace, event=ev.name, component=spec.name, component_state=st,
                    message=(f"after {len(trace)} events the plant can execute uncontrollable event '{ev.name}' "
                             f"but specification '{spec.name}' (in state '{st}') disables it"),
                    extra={"disabled_by": {comps[c].name: comps[c].states[s[c]] for c in dis}})
        raise AssertionError("the picked state violates no controllability condition")  # pragma: no cover

    return _safety(enc, run, bounds, bad, make, "uncontrollable_states")


def _inclusion(enc, run, bounds, n_first):
    comps = enc.components
    bad = _language_bad(enc, n_first)
    sides = {"first": [a.name for a in comps[:n_first]], "second": [a.name for a in comps[n_first:]]}

    def make(trace, s):
        for ev in enc.events:
            dis = [c for c in ev.participants if c >= n_first and comps[c].step(s[c], ev.name) is None]
            ok = all(comps[c].step(s[c], ev.name) is not None for c in ev.participants if c < n_first)
            if dis and ok:
                comp = comps[dis[0]]
                st = comp.states[s[dis[0]]]
                return Counterexample(
                    "language", trace, event=ev.name, component=comp.name, component_state=st,
                    message=(f"after {len(trace)} events the first side can execute '{ev.name}' but "
                             f"'{comp.name}' (in state '{st}') on the other side cannot"),
                    extra=dict(sides))
        raise AssertionError("the picked state violates no inclusion condition")  # pragma: no cover

    r = _safety(enc, run, _without_stop(bounds), bad, make, "violating_states")
    return r


def _without_stop(bounds: Bounds) -> Bounds:
    """The bounds without ``stop_early`` (kinds whose explicit counterparts always run to the end)."""
    return replace(bounds, stop_early=False)


def _invariant(enc, run, bounds, text):
    pred = bind(text, enc.components)
    bad = ~enc.predicate(pred) & enc.valid

    def make(trace, s):
        return Counterexample("invariant", trace, message=f"after {len(trace)} events the state violates: {pred.text}",
                              extra={"predicate": pred.text})

    return _safety(enc, run, bounds, bad, make, "violating_states")


def _deadlock(enc, run, bounds):
    dead = ~enc.marked & enc.valid
    for ev in enc.events:
        dead &= ~ev.guard

    def make(trace, s):
        return Counterexample("deadlock", trace,
                              message=f"deadlock after {len(trace)} events: no event is enabled and the state is not marked")

    r = _safety(enc, run, _without_stop(bounds), dead, make, "deadlock_states")
    if r.counterexample is not None:
        r = _with(r, cex=Counterexample(r.counterexample.kind, r.counterexample.trace, message=r.counterexample.message,
                                        extra={"deadlock_states": r.details["deadlock_states"]}))
    return r


def _reachable(enc, run, bounds, text):
    pred = bind(text, enc.components)
    target = enc.predicate(pred)
    reach, sweeps, complete = reachable_states(enc, run, until=target)
    if reach & target == enc.false:
        r, _ = _result(Verdict.FAIL, enc, run, reach, None, reason="the target is unreachable", proof=FIXPOINT,
                       details=_iterations(run, sweeps))
        return r
    layers = bfs_layers(enc, run, target)
    d, states, events = shortest_trace(enc, layers, target)
    trace = _trace(enc, states, events)
    neg = f"not ({text})"
    cex = Counterexample("invariant", trace, message=f"after {len(trace)} events the state violates: {neg}",
                         extra={"predicate": neg})
    r, _ = _result(Verdict.PASS, enc, run, reach, d, cex=cex, reason="the target is reachable", counted=complete,
                   details=_iterations(run, sweeps))
    return r


def check(problem: Problem, bounds: Bounds = Bounds(), *, progress: Callable[[Progress], None] | None = None,
          order="force", max_nodes: int | None = None, reordering: bool = False, fixpoint: str = "saturation",
          **_ignored) -> Result:
    """Decide ``problem`` by symbolic fixpoints within ``bounds``.

    Parameters
    ----------
    problem : Problem
    bounds : Bounds
    progress : callable, optional
    order : str or sequence of int
        Variable ordering (:func:`verifier.bdd.encoding.variable_order`).
    max_nodes : int, optional
        Bound on CUDD's live nodes (default: from the memory left).
    reordering : bool
        CUDD's dynamic reordering.
    fixpoint : {"saturation", "chaining", "bfs"}
        The strategy of the reachability and coreachability fixpoints (:data:`FIXPOINTS`);
        counterexamples come from breadth-first layers whatever the strategy.

    Examples
    --------
    >>> from verifier.model.automaton import Automaton, ComponentKind, Event
    >>> a = Event("a")
    >>> g = Automaton.from_transitions("G", ComponentKind.PLANT, [a], ["0", "1"], "0", [("0", "a", "1")], marked=["0"])
    >>> r = check(Problem("nonblocking", [g]))
    >>> r.verdict.value, r.counterexample.kind, r.states, r.transitions
    ('fail', 'deadlock', 2, 1)
    """
    t0 = time.monotonic()
    enc = None
    try:
        limits = bounds.limits()  # the deadline covers building the encoding too

        def guard():
            if limits.deadline is not None and time.monotonic() > limits.deadline:
                raise Stopped("time limit reached (building the transition relations)")
            why = limits.exceeded(0)
            if why:
                raise Stopped(why)

        enc = Encoding(problem.components, order=order, reordering=reordering, check=guard)
        run = Run(enc, bounds, progress, max_nodes, fixpoint=fixpoint, limits=limits)
        k = problem.kind
        if k is ProblemKind.NONBLOCKING:
            r = _nonblocking(enc, run, bounds)
        elif k is ProblemKind.CONTROLLABLE:
            r = _controllable(enc, run, bounds, len(problem.plants))
        elif k is ProblemKind.INVARIANT:
            r = _invariant(enc, run, bounds, problem.predicate)
        elif k is ProblemKind.DEADLOCK:
            r = _deadlock(enc, run, bounds)
        elif k is ProblemKind.REACHABLE:
            r = _reachable(enc, run, bounds, problem.predicate)
        elif k is ProblemKind.INCLUSION:
            r = _inclusion(enc, run, bounds, len(problem.plants))
        else:  # pragma: no cover
            raise ValueError(f"unknown problem kind {k!r}")
        return r
    except Stopped as exc:
        return _unknown(str(exc), enc, t0)
    except (MemoryError, ValueError) as exc:
        if isinstance(exc, ValueError) and "NULL" not in str(exc):
            raise
        return _unknown("memory limit reached (CUDD could not allocate a node)", enc, t0)


def _unknown(reason: str, enc, t0) -> Result:
    details = {} if enc is None else {"ordering": enc.ordering, **enc.statistics()}
    return Result(Verdict.UNKNOWN, 0, 0, time.monotonic() - t0, reason=reason, details=details, engine="bdd",
                  method="fixpoint")
