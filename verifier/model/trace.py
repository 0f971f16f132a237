"""Independent checking of counterexamples.

Every failing verdict carries a trace; this module re-executes it on the
original automata, one event at a time, with nothing but
:meth:`Automaton.step` (a dictionary lookup in the transition table): no
product encoding, no state index, none of the explicit engine's code.  It
then checks the claim
made at the end of the trace:

* ``uncontrollable``: the event is uncontrollable, every plant that has it
  enables it, the named specification has it and disables it, in the named
  state;
* ``deadlock``: the final state is unmarked and no event is enabled;
* ``livelock``: some event is enabled and no marked state is reachable from
  the final state (a plain depth-first search over tuples of local states up
  to :data:`DFS_STATES` states, then a breadth-first search on whole layers
  with numpy, :mod:`verifier.model.closure`, also on the automata's tables
  alone; bounded by ``max_states``: beyond the bound the claim is reported
  as not confirmed);
* ``invariant``: the predicate is false in the final state (evaluated by the
  predicate's name-based evaluator, not the vectorised one);
* ``language`` / ``marking``: the event (or the marking) differs between the
  two sides named in the counterexample.

Tests call :func:`check_counterexample` on every counterexample an engine
produces; the CLI reports the outcome as ``replayed``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from .automaton import Automaton, ComponentKind
from ..errors import ReplayError
from ..result import Counterexample, Trace

#: a livelock's closure up to this many states is searched by the plain depth-first search (faster than
#: numpy's passes on a few states); a larger one again by layers (:mod:`verifier.model.closure`).  The
#: depth-first search costs a step per event and participant: on koordwsp_block (130 events) 4,096
#: states of it took 0.3 s, the layered search of all 169,000 behind the livelock 0.25 s
DFS_STATES = 256

__all__ = ["ReplayError", "replay", "check_counterexample", "Confirmation"]


@dataclass(frozen=True)
class Confirmation:
    """The checker's answer: ``ok`` (confirmed) or not, and why.

    ``undecided`` marks the one answer that is neither a confirmation nor a
    refutation: the trace replays and its end state is unmarked with events
    enabled, but the search for a marked state passed ``max_states`` (the
    livelock claim is too big to check here; see :func:`check_counterexample`).
    ``final`` holds the end state's local state indices (order of
    ``trace.components``) for a caller that settles such a claim otherwise.
    """

    ok: bool
    message: str
    undecided: bool = False
    final: tuple[int, ...] | None = None

    def __bool__(self) -> bool:
        return self.ok


def _by_name(components: Sequence[Automaton], trace: Trace) -> list[Automaton]:
    idx = {a.name: a for a in components}
    missing = [c for c in trace.components if c not in idx]
    if missing:
        raise ReplayError(f"trace names unknown components: {', '.join(missing)}")
    return [idx[c] for c in trace.components]


def replay(trace: Trace, components: Sequence[Automaton]) -> list[int]:
    """Execute ``trace`` and return every component's final state index.

    Raises
    ------
    ReplayError
        If an event is not enabled by some component that has it, or a
        recorded state differs from the state reached.
    """
    comps = _by_name(components, trace)
    state = []
    for a, name in zip(comps, trace.initial):
        if a.states[a.initial] != name:
            raise ReplayError(f"{a.name}: initial state is '{a.states[a.initial]}', trace says '{name}'")
        state.append(a.initial)
    for i, step in enumerate(trace.steps, 1):
        new = []
        for a, q in zip(comps, state):
            if not a.has_event(step.event):
                new.append(q)
                continue
            t = a.step(q, step.event)
            if t is None:
                raise ReplayError(f"step {i} '{step.event}': not enabled in {a.name} (state '{a.states[q]}')")
            new.append(t)
        for a, q, name in zip(comps, new, step.states):
            if a.states[q] != name:
                raise ReplayError(f"step {i} '{step.event}': {a.name} reaches '{a.states[q]}', trace says '{name}'")
        state = new
    return state


def _enabled(comps, state, event) -> bool:
    for a, q in zip(comps, state):
        if a.has_event(event) and a.step(q, event) is None:
            return False
    return True


def _alphabet(comps) -> list[str]:
    seen = {}
    for a in comps:
        for e in a.events:
            seen.setdefault(e.name, e)
    return list(seen)


def _marked(comps, state) -> bool:
    return all(bool(a.marked[q]) for a, q in zip(comps, state))


def _reaches_marked(comps, state, max_states: int, deadline: float | None = None) -> bool | None:
    import time

    # each event with the components that have it (only they move): the cost of a state is the
    # sum of the events' participants, not events x components (100 automata of a grown line)
    moves = [(e, [(i, a) for i, a in enumerate(comps) if a.has_event(e)]) for e in _alphabet(comps)]
    start = tuple(state)
    seen = {start}
    stack = [start]
    popped = 0
    while stack:
        s = stack.pop()
        popped += 1
        if deadline is not None and popped % 4096 == 0 and time.monotonic() > deadline:
            return None
        if _marked(comps, s):
            return True
        for e, parts in moves:
            nxt = list(s)
            for i, a in parts:
                t = a.step(s[i], e)
                if t is None:
                    break
                nxt[i] = t
            else:
                t = tuple(nxt)
                if t not in seen:
                    if len(seen) >= max_states:
                        return None
                    seen.add(t)
                    stack.append(t)
    return False


def check_counterexample(
    cex: Counterexample,
    components: Sequence[Automaton],
    *,
    predicate=None,
    max_states: int = 2_000_000,
    deadline: float | None = None,
) -> Confirmation:
    """Replay ``cex`` on ``components`` and confirm its claim.

    Parameters
    ----------
    cex : Counterexample
    components : sequence of Automaton
        The automata of the check (any order; matched by name).
    predicate : Bound, optional
        For ``invariant`` counterexamples: the bound predicate.
    max_states : int
        Bound of the search that confirms a livelock.
    deadline : float, optional
        ``time.monotonic()`` value after which that search stops undecided.
    """
    try:
        final = replay(cex.trace, components)
    except ReplayError as exc:
        return Confirmation(False, f"trace does not replay: {exc}")
    comps = _by_name(components, cex.trace)
    names = {a.name: a for a in comps}
    kind = cex.kind
    if kind == "uncontrollable":
        ev = cex.event
        spec = names.get(cex.component)
        if spec is None or not spec.has_event(ev):
            return Confirmation(False, f"'{cex.component}' does not have event '{ev}'")
        kinds = {e.name: e for a in comps for e in a.events}
        if not kinds[ev].uncontrollable:
            return Confirmation(False, f"'{ev}' is not uncontrollable")
        for a, q in zip(comps, final):
            if a.kind is ComponentKind.PLANT and a.has_event(ev) and a.step(q, ev) is None:
                return Confirmation(False, f"plant {a.name} does not enable '{ev}'")
        q = final[comps.index(spec)]
        if spec.step(q, ev) is not None:
            return Confirmation(False, f"'{spec.name}' enables '{ev}'")
        if spec.states[q] != cex.component_state:
            return Confirmation(False, f"'{spec.name}' is in '{spec.states[q]}', not '{cex.component_state}'")
        return Confirmation(True, "confirmed")
    if kind in ("deadlock", "livelock"):
        if _marked(comps, final):
            return Confirmation(False, "the final state is marked")
        enabled = [e for e in _alphabet(comps) if _enabled(comps, final, e)]
        if kind == "deadlock":
            return Confirmation(not enabled, "confirmed" if not enabled else f"events are enabled: {enabled[:5]}")
        if not enabled:
            return Confirmation(False, "nothing is enabled: that is a deadlock, not a livelock")
        import time

        # a small closure by the plain search; a larger one by whole layers (verifier.model.closure)
        r = _reaches_marked(comps, final, min(max_states, DFS_STATES), deadline)
        if r is None and max_states > DFS_STATES and not (deadline is not None and time.monotonic() > deadline):
            from .closure import reaches_marked

            r = reaches_marked(comps, final, max_states, deadline)
        if r is None:

            why = ("the time limit came first" if deadline is not None and time.monotonic() > deadline
                   else f"more than {max_states:,} states to search from the final state")
            return Confirmation(False, f"not confirmed: {why}", undecided=True, final=tuple(final))
        return Confirmation(not r, "confirmed" if not r else "a marked state is reachable")
    if kind == "invariant":
        if predicate is None:
            return Confirmation(False, "no predicate given to confirm an invariant violation")
        st = {a.name: a.states[q] for a, q in zip(comps, final)}
        mk = {a.name: bool(a.marked[q]) for a, q in zip(comps, final)}
        holds = predicate.names(st, mk)
        return Confirmation(not holds, "confirmed" if not holds else "the predicate holds in the final state")
    if kind in ("language", "marking"):
        first = set(cex.extra.get("first", ()))
        second = set(cex.extra.get("second", ()))
        if not first or not second:
            return Confirmation(False, "the counterexample does not name its two sides")
        side_a = [(a, q) for a, q in zip(comps, final) if a.name in first]
        side_b = [(a, q) for a, q in zip(comps, final) if a.name in second]
        if kind == "marking":
            ma = all(bool(a.marked[q]) for a, q in side_a)
            mb = all(bool(a.marked[q]) for a, q in side_b)
            return Confirmation(ma != mb, "confirmed" if ma != mb else "both sides agree on the marking")
        ev = cex.event
        dis = names.get(cex.component)
        if dis is None or not dis.has_event(ev) or dis.step(final[comps.index(dis)], ev) is not None:
            return Confirmation(False, f"'{cex.component}' does not disable '{ev}'")
        other = side_b if cex.component in first else side_a
        for a, q in other:
            if a.has_event(ev) and a.step(q, ev) is None:
                return Confirmation(False, f"'{ev}' is not enabled on the other side ({a.name})")
        return Confirmation(True, "confirmed")
    return Confirmation(False, f"unknown counterexample kind '{kind}'")
