"""DESUMA / UMDES finite-state machines (``.fsm``): reader and writer.

Format
------
UMDES (University of Michigan DES library; DESUMA is its graphical front
end, Lafortune et al.) keeps one automaton per ``.fsm`` text file, as
documented in the library's "UMDES Software Library File Formats" page
("Individual FSM") shipped with DESUMA 2.0::

    3

    idle    1   1
    start   busy    c   o

    busy    0   2
    finish  idle    uc  o
    break   down    uc  o

    down    0   1
    repair  idle    c   uo

    EVENTS
    reset   c   o

* the first line is the number of states;
* each state: a line ``name marked count`` (marked 1 or 0, then the number of
  its transitions), followed by ``count`` lines ``event target [c|uc] [o|uo]``;
  the event properties default to controllable and observable (``c``, ``o``),
  as the UMDES page says, and may come in either order;
* the first state listed is the initial state (the UMDES convention; the
  format has no initial flag);
* an optional ``EVENTS`` section after the last state lists events that label
  no transition (``name [c|uc] [o|uo]``): blocked events of the alphabet.

Fields are separated by blanks or tabs; blank lines are ignored.  The
properties of an event must be the same on every transition it labels.

Semantics chosen
    The automaton's name is the file's stem (the format has no name); its kind
    is plant (the format has no kinds: select specifications with ``--specs``,
    or keep a model of several automata as a folder of ``.fsm`` files read by
    :func:`verifier.formats.io.read_model`).

Writing
    Kinds and propositions other than the marking cannot be written and are
    reported; names with blanks are changed (``_``) and reported; the initial
    state is written first.

Limitations
    Nondeterministic machines (UMDES allows them, and ``EMPTY_TRACE``
    transitions) are refused with the line of the second transition
    (:class:`~verifier.errors.UnsupportedError`).
"""

from __future__ import annotations

import re
from pathlib import Path

from ..model.automaton import MARKING, Automaton, ComponentKind, Event, EventKind
from ..model.model import Model
from . import text as _text
from .sniff import looks_like_umdes  # re-exported
from .common import MAX_ELEMENTS, EventTable, Notes, build_automaton, located_error, parse_count, rename_all

__all__ = ["read_umdes", "umdes_bytes", "looks_like_umdes"]

_PROPS = {"c": ("c", True), "uc": ("c", False), "o": ("o", True), "uo": ("o", False)}


def _props(fields, line, err, automaton):
    c, o = True, True
    seen = set()
    for f in fields:
        p = _PROPS.get(f.lower())
        if p is None:
            raise err(f"'{f}': an event property must be c, uc, o or uo", line=line, automaton=automaton)
        if p[0] in seen:
            raise err(f"two {'controllability' if p[0] == 'c' else 'observability'} properties", line=line,
                      automaton=automaton)
        seen.add(p[0])
        if p[0] == "c":
            c = p[1]
        else:
            o = p[1]
    return c, o


def read_umdes(path: str | Path, data: bytes | None = None, *, warnings: list | None = None,
               table: EventTable | None = None) -> Model:
    """Read a UMDES / DESUMA ``.fsm`` file: one automaton, a plant named after the file.

    Raises
    ------
    ModelError
        A wrong state count, a malformed line, an unknown target state, an
        event with two sets of properties.  The message names the line.
    UnsupportedError
        Nondeterminism.
    """
    path = str(path)
    err = located_error(path)
    if data is None:
        data = _text.read_bytes(path, "UMDES file", error=err)
    text = _text.decode_text(data, path, "UMDES file", error=err)
    name = Path(path).stem
    lines = [(i + 1, ln.split()) for i, ln in enumerate(text.splitlines()) if ln.strip()]
    if not lines:
        raise err("the file is empty: expected the number of states on the first line", line=1)
    ln0, f0 = lines[0]
    if len(f0) != 1:
        raise err(f"the first line must hold the number of states alone, got '{' '.join(f0)[:60]}'", line=ln0)
    n = parse_count(f0[0], err, "the number of states", line=ln0, maximum=MAX_ELEMENTS)
    if n == 0:
        raise err("the machine has no states (an automaton needs an initial state)", line=ln0)
    events = table or EventTable(err)
    props: dict[str, tuple[bool, bool, int]] = {}
    states: list[str] = []
    index: dict[str, int] = {}
    marked: list[bool] = []
    pending = []  # (source index, event, target name, line)
    k = 1
    for _ in range(n):
        if k >= len(lines):
            raise err(f"the file ends after {len(states)} of the {n} states", line=lines[-1][0])
        ln, f = lines[k]
        k += 1
        if len(f) != 3:
            raise err(f"a state line must be 'name marked transitions', got '{' '.join(f)[:60]}'", line=ln,
                      automaton=name)
        sname, mk, cnt = f
        if sname in index:
            raise err(f"state '{sname}' is listed twice", line=ln, automaton=name)
        if mk not in ("0", "1"):
            raise err(f"state '{sname}': the marked flag must be 1 or 0, got '{mk}'", line=ln, automaton=name)
        count = parse_count(cnt, err, f"the number of transitions of state '{sname}'", line=ln,
                            maximum=MAX_ELEMENTS)
        index[sname] = len(states)
        states.append(sname)
        marked.append(mk == "1")
        for _ in range(count):
            if k >= len(lines):
                raise err(f"state '{sname}' announces {count} transitions but the file ends", line=ln,
                          automaton=name)
            tl, tf = lines[k]
            k += 1
            if len(tf) < 2 or len(tf) > 4:
                raise err(f"a transition line must be 'event target [c|uc] [o|uo]', got '{' '.join(tf)[:60]}'",
                          line=tl, automaton=name)
            ev, tgt = tf[0], tf[1]
            c, o = _props(tf[2:], tl, err, name)
            old = props.get(ev)
            if old is not None and old[:2] != (c, o):
                raise err(f"event '{ev}' is {'c' if c else 'uc'}/{'o' if o else 'uo'} here but "
                          f"{'c' if old[0] else 'uc'}/{'o' if old[1] else 'uo'} at line {old[2]}", line=tl,
                          automaton=name)
            props.setdefault(ev, (c, o, tl))
            pending.append((index[sname], ev, tgt, tl))
    if k < len(lines):
        ln, f = lines[k]
        if f != ["EVENTS"]:
            raise err(f"after the {n} states: expected EVENTS or the end of the file, got '{' '.join(f)[:60]}'",
                      line=ln, automaton=name)
        for ln, f in lines[k + 1:]:
            if len(f) > 3:
                raise err(f"an EVENTS line must be 'event [c|uc] [o|uo]', got '{' '.join(f)[:60]}'", line=ln,
                          automaton=name)
            c, o = _props(f[1:], ln, err, name)
            old = props.get(f[0])
            if old is not None and old[:2] != (c, o):
                raise err(f"event '{f[0]}' is listed with other properties than at line {old[2]}", line=ln,
                          automaton=name)
            props.setdefault(f[0], (c, o, ln))
    trans = []
    for s, ev, tgt, tl in pending:
        t = index.get(tgt)
        if t is None:
            raise err(f"transition {states[s]} -{ev}-> {tgt}: '{tgt}' is not a state of the machine", line=tl,
                      automaton=name)
        trans.append((s, ev, t, tl))
    alphabet = [events.add(ev, EventKind.CONTROLLABLE if c else EventKind.UNCONTROLLABLE, o,
                           where=f"in {path} (line {ln})", line=ln, automaton=name)
                for ev, (c, o, ln) in props.items()]
    a = build_automaton(name, ComponentKind.PLANT, alphabet, states, 0, trans, marked, err)
    evs = {e.name: e for e in alphabet}
    evs[MARKING] = Event(MARKING, EventKind.PROPOSITION)
    return Model(name, evs, (a,), source=path, lines={name: 1})


_BLANK = re.compile(r"\s")


def _valid(name: str) -> bool:
    return bool(name) and not _BLANK.search(name)


def _fix(name: str) -> str:
    return _BLANK.sub("_", name) or "_"


def umdes_bytes(a: Automaton, notes: Notes | None = None) -> tuple[bytes, Notes]:
    """The automaton ``a`` as a ``.fsm`` file (initial state first), and the notes."""
    notes = notes if notes is not None else Notes()
    smap = rename_all(a.states, _valid, _fix)
    emap = rename_all(a.event_names, _valid, _fix)
    notes.states[a.name] = smap
    for k, v in emap.items():
        notes.events.setdefault(k, v)
    notes.renamed_summary(f"names in '{a.name}'", {**smap, **emap}, "UMDES names have no blanks")
    if a.kind is not ComponentKind.PLANT:
        notes.warn(f"UMDES machines have no kind: '{a.name}' ({a.kind.value}) is read back as a plant")
    if a.propositions:
        notes.warn(f"UMDES machines have one marking: the propositions {', '.join(sorted(a.propositions))} of "
                   f"'{a.name}' are not written")
    order = [a.initial] + [i for i in range(a.n_states) if i != a.initial]
    out = [f"{a.n_states}\n\n"]
    used = set()
    for i in order:
        row = a.delta[i]
        cols = [j for j in range(a.n_events) if row[j] >= 0]
        out.append(f"{smap[a.states[i]]}\t{1 if a.marked[i] else 0}\t{len(cols)}\n")
        for j in cols:
            e = a.events[j]
            used.add(j)
            out.append(f"{emap[e.name]}\t{smap[a.states[int(row[j])]]}\t{'c' if e.controllable else 'uc'}\t"
                       f"{'o' if e.observable else 'uo'}\n")
        out.append("\n")
    blocked = [a.events[j] for j in range(a.n_events) if j not in used]
    if blocked:
        out.append("EVENTS\n")
        for e in blocked:
            out.append(f"{emap[e.name]}\t{'c' if e.controllable else 'uc'}\t{'o' if e.observable else 'uo'}\n")
    return "".join(out).encode("utf-8"), notes

