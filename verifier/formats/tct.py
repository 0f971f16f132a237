"""TCT and PiTCT files: ASCII ``.ADS`` (read and written) and binary ``.DES`` (read; PiTCT's written).

TCT (Wonham et al., University of Toronto) describes a DES by a state count
(states ``0 .. size-1``, ``0`` initial), marker states and transitions
``source event target`` whose events are integer codes: **odd codes are
controllable, even ones uncontrollable**.  There are no event or state names
and no explicit alphabet (the alphabet is the set of events labelling
transitions).

ASCII ``.ADS`` (all TCT versions; the format TCT's ``FD`` command writes and
its ``create`` reads)::

    # CTCT ADS auto-generated
    MACHINE
    State size (State set will be (0,1....,size-1)):
    3
    Marker states:
    0
    Vocal states:
    Transitions:
    0 11 1
    1 10 0
    1 12 2
    2 13 0

``#`` lines are comments; the name is the first other line; ``Marker
states:`` lists one state a line (``*`` marks every state); ``Vocal
states:`` pairs ``state output`` (vocal outputs have no counterpart here:
they are reported and ignored); ``Transitions:`` triples.  Event codes are
read in the range 0 .. 65535 (TCT's ADS header says 0 .. 999, later 0 ..
9999; the 64-bit binary format has 16 bits).

Binary ``.DES`` files, read:

* **PiTCT / libtct 2.0** (PiTCT 1.x, the ``pitct`` Python package): a
  MessagePack map ``{"name": "libtct", "version": "2.0", "size": n, "init":
  0, "states": {i: {"marked": bool, "next": [[event, target], ...] | nil,
  "vocal": int}}}`` (``libtct/des_data.c``, ``filedes``/``getdes``);
* **CTCT 32-bit and 64-bit** (TCT for Windows, the Toronto TCT releases): a
  text header ended by byte 0x1A, the signature ``Z8^0L;1`` (32-bit) or
  ``Z8^0L;2`` (64-bit), the little-endian word 0xFF00AA55, then blocks
  ``(type, size)``; block 0 holds the state count, an initial-state indicator
  (0 for a DES, -1 for a control-data ``.DAT`` file, refused), the marker
  states ended by -1, and per state with transitions its number, a 16-bit
  count and the transitions -- 32-bit: one word, event in the top 10 bits and
  target in the low 22; 64-bit: a target and an event of 8 bytes each --
  ended by -1; vocal states follow.  This is the layout two independent
  readers and writers of the format agree on (IDES' ``TCTPlugin``, Ma Chuan's
  STS package); it was not checked against files from a TCT installation, as
  none runs here.

Written: ``.ADS``, and ``.DES`` in the PiTCT / libtct 2.0 form (which the
``pitct`` package, installed for the tests, reads); a TCT for Windows user
converts to ``.ADS``, which every TCT reads.

Names, kinds, observability, blocked events
    TCT keeps none of them.  The writers keep them where TCT does not look:
    ``# verifier ...`` comment lines in an ``.ADS`` file (``# verifier event
    11 "start"``, ``# verifier state 1 "busy"``, ``# verifier kind spec``,
    ``# verifier name "M1"``), an extra ``"verifier"`` entry in the PiTCT map
    (libtct reads its five keys by name and ignores it).  The readers use
    them when present; otherwise an event is named by its code and a state
    by its number, and the DES is a plant named after its name line (``.ADS``)
    or file (``.DES``).  What TCT itself cannot see is reported on writing:
    events that label no transition (TCT's alphabet is the set of events on
    transitions, so such an event no longer blocks), unobservable events,
    kinds, and propositions other than the marking (not written).
Event codes on writing
    An event whose name is a code of the right parity (``11`` controllable,
    ``10`` uncontrollable) keeps it, so TCT files convert back and forth with
    the same codes; the others take the smallest free code of their parity.
"""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path

from ..errors import ModelError
from ..model.automaton import MARKING, Automaton, ComponentKind, Event, EventKind
from ..model.model import Model
from . import text as _text
from .sniff import CTCT_SIGNATURES, looks_like_ads, looks_like_des  # re-exported
from .common import (MAX_ELEMENTS, EventTable, Notes, build_automaton, kind_word, located_error, parse_count)

__all__ = ["read_ads", "read_des", "ads_bytes", "des_bytes", "event_codes", "looks_like_ads", "looks_like_des",
           "MAX_CODE"]

#: Largest event code read or written.
MAX_CODE = 65535
_KINDS = {"plant": ComponentKind.PLANT, "spec": ComponentKind.SPEC, "supervisor": ComponentKind.SUPERVISOR,
          "property": ComponentKind.PROPERTY}
_HEADERS = (("state size", "size"), ("marker states", "marker"), ("vocal states", "vocal"),
            ("transitions", "trans"))


class _Annotations:
    """The ``# verifier`` comments of an ADS file (or the ``verifier`` entry of a PiTCT map)."""

    def __init__(self):
        self.events: dict[int, tuple[str, bool]] = {}
        self.states: dict[int, str] = {}
        self.kind: ComponentKind | None = None
        self.name: str | None = None


_ANN = re.compile(r"#\s*verifier\s+(event|state|kind|name)\s+(.*)$")


def _parse_annotation(line_text: str, ann: _Annotations, err, line: int) -> None:
    m = _ANN.match(line_text.strip())
    if not m:
        return
    what, rest = m.group(1), m.group(2).strip()
    try:
        if what in ("event", "state"):
            num, _, tail = rest.partition(" ")
            code = parse_count(num, err, f"the {what} number of a '# verifier {what}' comment", line=line,
                               maximum=MAX_ELEMENTS)
            tail = tail.strip()
            unobs = tail.endswith(" unobservable")
            if unobs:
                tail = tail[: -len(" unobservable")].strip()
            name = json.loads(tail)
            if not isinstance(name, str) or not name:
                raise ValueError
            if what == "event":
                ann.events[code] = (name, not unobs)
            else:
                ann.states[code] = name
        elif what == "kind":
            k = _KINDS.get(rest.lower())
            if k is None:
                raise err(f"'# verifier kind {rest[:20]}': the kind must be plant, spec, supervisor or property",
                          line=line)
            ann.kind = k
        else:
            name = json.loads(rest)
            if not isinstance(name, str) or not name:
                raise ValueError
            ann.name = name
    except (ValueError, RecursionError):
        raise err(f"malformed '# verifier {what}' comment (expected a number and a quoted name)", line=line) from None


def _assemble(name, size, marked_states, trans, ann: _Annotations, err, table: EventTable, where: str,
              warnings, vocal: int = 0) -> Automaton:
    """The automaton of a TCT DES: states 0..size-1 (0 initial), codes -> events."""
    if size == 0:
        raise err("the DES has no states (an automaton needs an initial state)", line=None, automaton=name)
    states = [ann.states.get(i, str(i)) for i in range(size)]
    if len(set(states)) != size:
        dup = next(s for s in states if states.count(s) > 1)
        raise err(f"the '# verifier state' comments name two states '{dup}'", line=None, automaton=name)
    marked = [False] * size
    for s, line in marked_states:
        if s >= size:
            raise err(f"marker state {s} is not a state (the states are 0 .. {size - 1})", line=line, automaton=name)
        marked[s] = True
    codes: dict[int, Event] = {}
    ann_names = {}
    for code, (ename, obs) in sorted(ann.events.items()):
        ann_names[code] = (ename, obs)
    out = []
    for s, code, t, line in trans:
        for x in (s, t):
            if x >= size:
                raise err(f"transition {s} {code} {t}: state {x} is not a state (the states are 0 .. {size - 1})",
                          line=line, automaton=name)
        if code > MAX_CODE:
            raise err(f"event code {code} is larger than {MAX_CODE}", line=line, automaton=name)
        codes.setdefault(code, None)
        out.append((s, code, t, line))
    for code in ann_names:
        codes.setdefault(code, None)
    alphabet = []
    for code in codes:
        ename, obs = ann_names.get(code, (str(code), True))
        kind = EventKind.CONTROLLABLE if code % 2 else EventKind.UNCONTROLLABLE
        e = table.add(ename, kind, obs, where=f"in {where}", automaton=name)
        codes[code] = e
        alphabet.append(e)
    if vocal:
        warnings.append(f"'{name}': {vocal} vocal output(s) have no counterpart here and are ignored")
    return build_automaton(ann.name or name, ann.kind or ComponentKind.PLANT, alphabet, states, 0,
                           [(s, codes[c].name, t, line) for s, c, t, line in out], marked, err)


def _model(path: str, a: Automaton) -> Model:
    events = {e.name: e for e in a.events}
    events[MARKING] = Event(MARKING, EventKind.PROPOSITION)
    return Model(a.name, events, (a,), source=path, lines={a.name: 1})


# -- ADS ------------------------------------------------------------------------------------------------


def read_ads(path: str | Path, data: bytes | None = None, *, warnings: list | None = None,
             table: EventTable | None = None) -> Model:
    """Read a TCT ASCII ``.ADS`` file: one DES.

    Raises
    ------
    ModelError
        A missing header or size, a malformed line, a state or code out of range.
    UnsupportedError
        Nondeterminism (two targets for one state and code).
    """
    path = str(path)
    err = located_error(path)
    warnings = warnings if warnings is not None else []
    if data is None:
        data = _text.read_bytes(path, "TCT .ADS file", error=err)
    text = _text.decode_text(data, path, "TCT .ADS file", error=err)
    ann = _Annotations()
    name = None
    section = None
    size = None
    marked: list[tuple[int, int]] = []
    trans: list[tuple[int, int, int, int]] = []
    vocal = 0
    all_marked = False
    for i, raw in enumerate(text.splitlines(), 1):
        s = raw.strip()
        if not s:
            continue
        if s.startswith("#"):
            _parse_annotation(s, ann, err, i)
            continue
        low = s.lower()
        head = next((key for prefix, key in _HEADERS if low.startswith(prefix)), None)
        if name is None:
            if head is not None:
                raise err("the DES name is missing: expected it on the first line that is not a comment", line=i)
            name = s
            continue
        if head is not None:
            order = [k for _, k in _HEADERS]
            if section is not None and order.index(head) <= order.index(section):
                raise err(f"the '{s.split(':')[0]}' section comes again or out of order", line=i)
            if head != "size" and size is None:
                raise err("the state size is missing before this section", line=i)
            section = head
            continue
        f = s.split()
        if section is None:
            raise err(f"unexpected line before 'State size': '{s[:60]}'", line=i)
        if section == "size":
            if size is not None or len(f) != 1:
                raise err(f"the state size must be one number alone on its line, got '{s[:60]}'", line=i)
            size = parse_count(f[0], err, "the state size", line=i, maximum=MAX_ELEMENTS)
        elif section == "marker":
            if f == ["*"]:
                all_marked = True
                continue
            if len(f) != 1:
                raise err(f"a marker state must be one number alone on its line, got '{s[:60]}'", line=i)
            marked.append((parse_count(f[0], err, "a marker state", line=i, maximum=MAX_ELEMENTS), i))
        elif section == "vocal":
            if len(f) != 2:
                raise err(f"a vocal state line must be 'state output', got '{s[:60]}'", line=i)
            for x in f:
                parse_count(x, err, "a vocal state or output", line=i, maximum=MAX_ELEMENTS)
            vocal += 1
        else:
            if len(f) != 3:
                raise err(f"a transition must be 'source event target', got '{s[:60]}'", line=i)
            src, code, tgt = (parse_count(x, err, w, line=i, maximum=MAX_ELEMENTS if w != "the event code" else MAX_CODE)
                              for x, w in zip(f, ("the source state", "the event code", "the target state")))
            trans.append((src, code, tgt, i))
    if name is None:
        raise err("the file holds no DES (no name line)", line=1)
    if size is None:
        raise err("the file has no 'State size' section", line=None)
    if all_marked:
        marked = [(k, None) for k in range(size)]
    a = _assemble(name, size, marked, trans, ann, err, table or EventTable(err), path, warnings, vocal)
    return _model(path, a)


def event_codes(events) -> dict[str, int]:
    """TCT codes for ``events``: a name that is a code of the right parity keeps it; the rest take the smallest
    free code of their parity (odd controllable, even uncontrollable).

    Raises
    ------
    ModelError
        More events of one parity than codes up to :data:`MAX_CODE`.
    """
    events = list(dict.fromkeys(events))
    codes: dict[str, int] = {}
    used: set[int] = set()
    for e in events:
        if re.fullmatch(r"0|[1-9][0-9]{0,4}", e.name):
            c = int(e.name)
            if c <= MAX_CODE and (c % 2 == 1) == e.controllable and c not in used:
                codes[e.name] = c
                used.add(c)
    nxt = {True: 1, False: 0}
    for e in events:
        if e.name in codes:
            continue
        c = nxt[e.controllable]
        while c in used:
            c += 2
        if c > MAX_CODE:
            raise ModelError(f"more {'controllable' if e.controllable else 'uncontrollable'} events than TCT codes "
                             f"up to {MAX_CODE}")
        codes[e.name] = c
        used.add(c)
        nxt[e.controllable] = c + 2
    return codes


def _tct_order(a: Automaton) -> list[int]:
    """State order with the initial state first (TCT's state 0)."""
    return [a.initial] + [i for i in range(a.n_states) if i != a.initial]


def _losses(a: Automaton, notes: Notes, fmt: str) -> None:
    used = {e for _, e, _ in a.transitions()}
    blocked = [a.events[j].name for j in range(a.n_events) if j not in used]
    if blocked:
        shown = ", ".join(blocked[:4]) + (f" and {len(blocked) - 4} more" if len(blocked) > 4 else "")
        notes.warn(f"TCT has no alphabet: in '{a.name}' the events {shown} label no transition, so TCT does not "
                   f"see them (they block in the verifier; kept in the {fmt})")
    if any(not e.observable for e in a.events):
        notes.warn(f"TCT DES files have no observability: the unobservable events of '{a.name}' are kept in the "
                   f"{fmt} only")
    if a.kind is not ComponentKind.PLANT:
        notes.warn(f"TCT DES files have no kind: the kind of '{a.name}' ({a.kind.value}) is kept in the {fmt} only")
    if a.propositions:
        notes.warn(f"TCT DES files have one marking: the propositions {', '.join(sorted(a.propositions))} of "
                   f"'{a.name}' are not written")


def _tct_name(name: str) -> str:
    s = re.sub(r"[^A-Za-z0-9_]", "_", name) or "DES"
    return s if not s[0].isdigit() else "D" + s


def ads_bytes(a: Automaton, codes: dict[str, int], notes: Notes | None = None) -> tuple[bytes, Notes]:
    """``a`` as a TCT ``.ADS`` file, events coded by ``codes`` (see :func:`event_codes`)."""
    notes = notes if notes is not None else Notes()
    _losses(a, notes, "'# verifier' comments")
    order = _tct_order(a)
    num = {old: new for new, old in enumerate(order)}
    notes.states[a.name] = {a.states[old]: a.states[old] for old in order}
    for e in a.events:
        notes.events.setdefault(e.name, e.name)
    out = ["# CTCT ADS written by verifier (TCT reads the lines below; '# verifier' lines keep what TCT has no\n"
           "# place for: names, kind, events without transitions, observability)\n"]
    out.append(f"# verifier name {json.dumps(a.name)}\n# verifier kind {kind_word(a.kind)}\n")
    for e in a.events:
        out.append(f"# verifier event {codes[e.name]} {json.dumps(e.name)}{'' if e.observable else ' unobservable'}\n")
    for new, old in enumerate(order):
        out.append(f"# verifier state {new} {json.dumps(a.states[old])}\n")
    out.append(f"\n{_tct_name(a.name)}\n\nState size (State set will be (0,1....,size-1)):\n"
               f"# <-- Enter state size, in range 0 to 2000000, on line below.\n{a.n_states}\n\n")
    out.append("Marker states:\n# <-- Enter marker states, one per line.\n# To mark all states, enter *.\n"
               "# If no marker states, leave line blank.\n# End marker list with blank line.\n")
    for new, old in enumerate(order):
        if a.marked[old]:
            out.append(f"{new}\n")
    out.append("\nVocal states:\n# <-- Enter vocal output states, one per line.\n"
               "# Format: State  Vocal_Output.  Vocal_Output in range 10 to 99.\n# Example: 0 10\n"
               "# If no vocal states, leave line blank.\n# End vocal list with blank line.\n\n")
    out.append("Transitions:\n# <-- Enter transition triple, one per line.\n"
               "# Format: Exit_(Source)_State  Transition_Label  Entrance_(Target)_State.\n"
               "# Transition_Label in range 0 to 9999.\n# Example: 2 0 1 (for transition labeled 0 from state 2 "
               "to state 1).\n")
    for new, old in enumerate(order):
        row = a.delta[old]
        for j in sorted(range(a.n_events), key=lambda j: codes[a.events[j].name]):
            if row[j] >= 0:
                out.append(f"{new:<5} {codes[a.events[j].name]:<4} {num[int(row[j])]:<5}\n")
    return "".join(out).encode("utf-8"), notes


# -- MessagePack (the subset libtct writes) ---------------------------------------------------------------


class _MsgpackError(ModelError):
    def __init__(self, reason, offset):
        super().__init__(reason)
        self.reason = reason
        self.offset = offset


_MAX_DEPTH = 8


def _unpack(data: bytes):
    """Decode one MessagePack value (nil, bool, int, str, array, map; depth at most 8)."""
    pos = 0
    n = len(data)

    def take(k):
        nonlocal pos
        if pos + k > n:
            raise _MsgpackError("the file ends inside a value", pos)
        b = data[pos:pos + k]
        pos += k
        return b

    def value(depth):
        nonlocal pos
        if depth > _MAX_DEPTH:
            raise _MsgpackError(f"values nested more than {_MAX_DEPTH} deep", pos)
        start = pos
        t = take(1)[0]
        if t <= 0x7F:
            return t
        if t >= 0xE0:
            return t - 0x100
        if 0x80 <= t <= 0x8F:
            return mapping(t & 0x0F, depth)
        if 0x90 <= t <= 0x9F:
            return array(t & 0x0F, depth)
        if 0xA0 <= t <= 0xBF:
            return string(t & 0x1F)
        if t == 0xC0:
            return None
        if t in (0xC2, 0xC3):
            return t == 0xC3
        ints = {0xCC: ">B", 0xCD: ">H", 0xCE: ">I", 0xCF: ">Q", 0xD0: ">b", 0xD1: ">h", 0xD2: ">i", 0xD3: ">q"}
        if t in ints:
            fmt = ints[t]
            return struct.unpack(fmt, take(struct.calcsize(fmt)))[0]
        if t in (0xD9, 0xDA, 0xDB):
            k = struct.unpack({0xD9: ">B", 0xDA: ">H", 0xDB: ">I"}[t], take({0xD9: 1, 0xDA: 2, 0xDB: 4}[t]))[0]
            return string(k)
        if t in (0xDC, 0xDD):
            k = struct.unpack(">H" if t == 0xDC else ">I", take(2 if t == 0xDC else 4))[0]
            return array(k, depth)
        if t in (0xDE, 0xDF):
            k = struct.unpack(">H" if t == 0xDE else ">I", take(2 if t == 0xDE else 4))[0]
            return mapping(k, depth)
        raise _MsgpackError(f"unsupported MessagePack type 0x{t:02x} (libtct writes maps, arrays, integers, "
                            "booleans, strings and nil)", start)

    def string(k):
        b = take(k)
        try:
            return b.decode("utf-8")
        except UnicodeDecodeError:
            raise _MsgpackError("a string is not valid UTF-8", pos - k) from None

    def array(k, depth):
        if k > n - pos:
            raise _MsgpackError(f"an array of {k:,} elements is longer than the file", pos)
        return [value(depth + 1) for _ in range(k)]

    def mapping(k, depth):
        if 2 * k > n - pos:
            raise _MsgpackError(f"a map of {k:,} entries is longer than the file", pos)
        out = {}
        for _ in range(k):
            at = pos
            key = value(depth + 1)
            if isinstance(key, (list, dict)):
                raise _MsgpackError("a map key is an array or a map", at)
            if key in out:
                raise _MsgpackError(f"the key {key!r} appears twice in a map", at)
            out[key] = value(depth + 1)
        return out

    v = value(0)
    if pos != n:
        raise _MsgpackError(f"{n - pos} bytes after the end of the document", pos)
    return v


def _pack(v) -> bytes:
    if v is None:
        return b"\xc0"
    if v is True:
        return b"\xc3"
    if v is False:
        return b"\xc2"
    if isinstance(v, int):
        if 0 <= v <= 0x7F:
            return bytes([v])
        if -32 <= v < 0:
            return struct.pack(">b", v)
        if 0 <= v <= 0xFFFFFFFF:
            return (b"\xcc" + struct.pack(">B", v)) if v <= 0xFF else (b"\xcd" + struct.pack(">H", v)) if v <= 0xFFFF \
                else b"\xce" + struct.pack(">I", v)
        if v >= 0:
            return b"\xcf" + struct.pack(">Q", v)
        return b"\xd3" + struct.pack(">q", v)
    if isinstance(v, str):
        b = v.encode("utf-8")
        k = len(b)
        head = bytes([0xA0 | k]) if k < 32 else (b"\xd9" + struct.pack(">B", k)) if k <= 0xFF else \
            (b"\xda" + struct.pack(">H", k)) if k <= 0xFFFF else b"\xdb" + struct.pack(">I", k)
        return head + b
    if isinstance(v, (list, tuple)):
        k = len(v)
        head = bytes([0x90 | k]) if k < 16 else (b"\xdc" + struct.pack(">H", k)) if k <= 0xFFFF else \
            b"\xdd" + struct.pack(">I", k)
        return head + b"".join(_pack(x) for x in v)
    if isinstance(v, dict):
        k = len(v)
        head = bytes([0x80 | k]) if k < 16 else (b"\xde" + struct.pack(">H", k)) if k <= 0xFFFF else \
            b"\xdf" + struct.pack(">I", k)
        return head + b"".join(_pack(a) + _pack(b) for a, b in v.items())
    raise TypeError(type(v).__name__)  # pragma: no cover - the writer packs the types above only


# -- DES ------------------------------------------------------------------------------------------------


def read_des(path: str | Path, data: bytes | None = None, *, warnings: list | None = None,
             table: EventTable | None = None) -> Model:
    """Read a binary TCT ``.DES`` file (PiTCT / libtct 2.0, or CTCT 32-bit or 64-bit): one DES.

    Raises
    ------
    ModelError
        Not one of these formats, a control-data (``.DAT``) file, a truncated
        or inconsistent file (the message gives the byte offset).
    UnsupportedError
        Nondeterminism.
    """
    path = str(path)
    err = located_error(path)
    warnings = warnings if warnings is not None else []
    if data is None:
        data = _text.read_bytes(path, "TCT .DES file", error=err)
    flavour = looks_like_des(data)
    table = table or EventTable(err)
    if flavour == "pitct":
        a = _read_pitct(path, data, err, table, warnings)
    elif flavour == "ctct":
        a = _read_ctct(path, data, err, table, warnings)
    else:
        raise err("not a TCT .DES file: neither PiTCT's MessagePack map (\"name\": \"libtct\") nor the CTCT "
                  "signature (Z8^0L;1 or Z8^0L;2 after byte 0x1A)", line=None)
    return _model(path, a)


def _read_pitct(path, data, err, table, warnings) -> Automaton:
    try:
        doc = _unpack(data)
    except _MsgpackError as exc:
        raise err(f"malformed PiTCT .DES file: {exc.reason} (at byte {exc.offset})", line=None) from None

    def need(d, key, typ, what):
        if not isinstance(d, dict) or key not in d:
            raise err(f"malformed PiTCT .DES file: {what} has no '{key}'", line=None)
        v = d[key]
        if typ is int and (not isinstance(v, int) or isinstance(v, bool)):
            raise err(f"malformed PiTCT .DES file: '{key}' of {what} must be an integer", line=None)
        if typ is not int and not isinstance(v, typ):
            raise err(f"malformed PiTCT .DES file: '{key}' of {what} must be a {typ.__name__}", line=None)
        return v

    if need(doc, "name", str, "the document") != "libtct":
        raise err("not a PiTCT .DES file: 'name' is not \"libtct\"", line=None)
    version = need(doc, "version", str, "the document")
    if version != "2.0":
        raise err(f"PiTCT .DES version {version[:20]!r} is not supported (version 2.0 is)", line=None)
    size = need(doc, "size", int, "the document")
    init = need(doc, "init", int, "the document")
    if init == -1:
        raise err("this is a control-data (.DAT) file, not a DES", line=None)
    if size < 0 or size > MAX_ELEMENTS:
        raise err(f"the state count {size} is out of range (0 .. {MAX_ELEMENTS:,})", line=None)
    if init != 0 and size:
        raise err(f"the initial state is {init}: TCT's initial state is always 0", line=None)
    states = need(doc, "states", dict, "the document")
    if set(states) != set(range(size)):
        raise err(f"'states' must have the keys 0 .. {size - 1}", line=None)
    ann = _Annotations()
    extra = doc.get("verifier")
    if extra is not None:
        _pitct_annotations(extra, ann, err)
    marked, trans, vocal = [], [], 0
    for i in range(size):
        st = states[i]
        if need(st, "marked", bool, f"state {i}"):
            marked.append((i, None))
        nxt = st.get("next") if isinstance(st, dict) else None
        if nxt is not None:
            if not isinstance(nxt, list):
                raise err(f"malformed PiTCT .DES file: 'next' of state {i} must be an array or nil", line=None)
            for tr in nxt:
                if (not isinstance(tr, list) or len(tr) != 2 or not all(isinstance(x, int) and not isinstance(x, bool)
                                                                        and x >= 0 for x in tr)):
                    raise err(f"malformed PiTCT .DES file: a transition of state {i} must be [event, target]",
                              line=None)
                trans.append((i, tr[0], tr[1], None))
        v = st.get("vocal", 0) if isinstance(st, dict) else 0
        if isinstance(v, int) and v > 0:
            vocal += 1
    return _assemble(Path(path).stem, size, marked, trans, ann, err, table, path, warnings, vocal)


def _pitct_annotations(extra, ann: _Annotations, err) -> None:
    bad = err("malformed 'verifier' entry in the PiTCT .DES file", line=None)
    if not isinstance(extra, dict):
        raise bad
    name = extra.get("name")
    if name is not None:
        if not isinstance(name, str) or not name:
            raise bad
        ann.name = name
    kind = extra.get("kind")
    if kind is not None:
        if kind not in _KINDS:
            raise bad
        ann.kind = _KINDS[kind]
    for code, v in (extra.get("events") or {}).items():
        if (not isinstance(code, int) or not isinstance(v, list) or len(v) != 2 or not isinstance(v[0], str)
                or not v[0] or not isinstance(v[1], bool)):
            raise bad
        ann.events[code] = (v[0], v[1])
    names = extra.get("states") or []
    if not isinstance(names, list) or not all(isinstance(s, str) and s for s in names):
        raise bad
    ann.states = dict(enumerate(names))


def _read_ctct(path, data, err, table, warnings) -> Automaton:
    k = data.find(b"\x1a", 0, 4096)
    bits = CTCT_SIGNATURES[data[k + 1:k + 8]]
    pos = k + 8
    n = len(data)
    word = "<i" if bits == 32 else "<q"
    wsize = 4 if bits == 32 else 8

    def get(fmt, size, what):
        nonlocal pos
        if pos + size > n:
            raise err(f"truncated CTCT .DES file: the file ends inside {what} (at byte {pos})", line=None)
        v = struct.unpack_from(fmt, data, pos)[0]
        pos += size
        return v

    if get("<I", 4, "the byte-order word") != 0xFF00AA55:
        raise err("the CTCT .DES byte-order word is not 0xFF00AA55 (a big-endian file?)", line=None)
    while True:
        btype = get("<i", 4, "a block header")
        bsize = get("<i", 4, "a block header")
        if btype == 0:
            break
        if btype == -1:
            raise err("the CTCT .DES file has no DES block (block type 0)", line=None)
        if bsize < 0 or pos + bsize > n:
            raise err(f"a CTCT .DES block of {bsize} bytes runs past the end of the file (at byte {pos})", line=None)
        pos += bsize
    size = get(word, wsize, "the state count")
    if size < 0 or size > MAX_ELEMENTS:
        raise err(f"the state count {size} is out of range (0 .. {MAX_ELEMENTS:,})", line=None)
    if get(word, wsize, "the initial-state indicator") == -1:
        raise err("this is a control-data (.DAT) file, not a DES", line=None)
    marked = []
    while True:
        s = get(word, wsize, "the marker states")
        if s == -1:
            break
        if not 0 <= s < size:
            raise err(f"marker state {s} is not a state (the states are 0 .. {size - 1}; at byte {pos - wsize})",
                      line=None)
        marked.append((s, None))
    trans = []
    while True:
        src = get(word, wsize, "the transitions")
        if src == -1:
            break
        if not 0 <= src < size:
            raise err(f"transition source {src} is not a state (at byte {pos - wsize})", line=None)
        count = get("<H", 2, "a transition count")
        for _ in range(count):
            if bits == 32:
                w = get("<I", 4, "a transition")
                trans.append((src, w >> 22, w & 0x3FFFFF, None))
            else:
                tgt = get("<q", 8, "a transition")
                ev = get("<q", 8, "a transition") & 0xFFFF
                if tgt < 0:
                    raise err(f"transition target {tgt} is not a state (at byte {pos - 16})", line=None)
                trans.append((src, ev, tgt, None))
    if pos + wsize <= n and struct.unpack_from(word, data, pos)[0] != -1:
        warnings.append(f"'{Path(path).stem}': the CTCT vocal outputs have no counterpart here and are ignored")
    return _assemble(Path(path).stem, size, marked, trans, _Annotations(), err, table, path, warnings, 0)


def des_bytes(a: Automaton, codes: dict[str, int], notes: Notes | None = None) -> tuple[bytes, Notes]:
    """``a`` as a PiTCT / libtct 2.0 ``.DES`` file, events coded by ``codes``."""
    notes = notes if notes is not None else Notes()
    _losses(a, notes, "'verifier' entry of the PiTCT file")
    order = _tct_order(a)
    num = {old: new for new, old in enumerate(order)}
    notes.states[a.name] = {s: s for s in a.states}
    for e in a.events:
        notes.events.setdefault(e.name, e.name)
    states = {}
    for new, old in enumerate(order):
        row = a.delta[old]
        nxt = sorted((codes[a.events[j].name], num[int(row[j])]) for j in range(a.n_events) if row[j] >= 0)
        states[new] = {"marked": bool(a.marked[old]), "next": [list(t) for t in nxt] or None, "vocal": 0}
    doc = {"name": "libtct", "version": "2.0", "size": a.n_states, "init": 0, "states": states,
           "verifier": {"name": a.name, "kind": kind_word(a.kind),
                        "events": {codes[e.name]: [e.name, e.observable] for e in a.events},
                        "states": [a.states[old] for old in order]}}
    return _pack(doc), notes
