"""CIF (Eclipse ESCET) plain automata (``.cif``): reader of a subset, and writer.

Format
------
CIF is the modelling language of Eclipse ESCET (https://eclipse.dev/escet/cif;
the grammar and lexical syntax of its language reference, CIF 3 as ESCET 0.x
to 7.x write it).  Supervisory-control models of plain automata use this
part of it, which is what this module reads::

    controllable c_start;
    uncontrollable u_done;

    group cell:
      plant automaton machine:
        location idle:
          initial;
          marked;
          edge c_start goto busy;
        location busy:
          edge u_done goto idle;
      end
    end

    requirement buffer:
      alphabet c_start, u_done;
      location empty: initial; marked; edge u_done goto full;
      location full: edge c_start goto empty;
    end

The subset
    * event declarations ``controllable a, b;``, ``uncontrollable u;`` and the
      forms with ``event`` (``controllable event a;``), at the top level, in
      groups and in automata; an event declared without controllability
      (``event e;``) is refused, since its kind would be a guess;
    * automata ``plant|requirement|supervisor [automaton] NAME: ... end``, and
      ``automaton NAME: ... end`` without a supervisory kind, read as a
      *property* automaton (the kind of automaton a synthesis ignores);
    * ``alphabet e1, e2;`` (an explicit alphabet: its events that label no
      edge are blocked) and ``alphabet;``; without it, the alphabet is the set
      of events on the edges, as in CIF;
    * locations ``location NAME: ...`` (or ``location NAME;``, and one
      nameless ``location:`` in an automaton of one location, named ``_``)
      with ``initial;``, ``marked;`` and ``edge e1, e2 [goto L];`` (no
      ``goto``: a self-loop);
    * groups ``group NAME: ... end`` nested at most :data:`MAX_DEPTH` deep;
      automata and events inside groups get qualified names (``cell.machine``),
      and names in edges and alphabets are resolved as CIF resolves them (the
      innermost scope holding the first part of the name, then down).

    Every other construct is refused with its line and a message saying it is
    outside the subset: variables (``disc``, ``cont``, ``alg``, ``input``),
    guards (``when``), updates (``do``), ``tau`` edges, channels (typed events,
    ``!``/``?``), invariants, ``initial``/``marked`` predicates, ``urgent``,
    functions, constants, types, enumerations, imports, component definitions
    and instantiations, annotations, I/O declarations, and absolute names.
    Automata need exactly one initial location (several are refused as
    :class:`~verifier.errors.UnsupportedError`, like nondeterminism: two edges
    with one event from one location to two targets).

    The tokenizer and the recursive-descent parser are hand-written; the
    parser's recursion is the nesting of groups, bounded by :data:`MAX_DEPTH`.
    CIF files are ASCII (the language reference says so): another character
    is an error naming its line.

Writing
    Names are written as they are when they are CIF identifiers, or dotted
    paths of identifiers, which become groups (``cell.machine``: a group
    ``cell`` holding the automaton ``machine``; an event ``cell.e`` is
    declared in that group); keywords are escaped with ``$``.  Other names
    (``machine[1]``) are changed into identifiers (``machine_1_``) and
    reported.  CIF has no observability and no propositions beyond the
    marking: unobservable events and other propositions are reported as lost;
    a property automaton is written without a supervisory kind.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ModelError, UnsupportedError
from ..model.automaton import MARKING, ComponentKind, Event, EventKind
from ..model.model import Model
from . import text as _text
from .sniff import looks_like_cif  # re-exported
from .common import EventTable, Notes, build_automaton, located_error, rename_all, unique_name

__all__ = ["read_cif", "cif_bytes", "looks_like_cif", "MAX_DEPTH", "KEYWORDS"]

#: Deepest nesting of groups read.
MAX_DEPTH = 64

KEYWORDS = frozenset("""
alg alphabet any attr automaton bool break case const cont continue controllable def der dict disables disc dist do
edge elif else end enum equation event false file final for func goto group id if import initial input int invariant
list location marked monitor namespace needs now plant post pre print printfile real requirement return self set
string supervisor svgcopy svgfile svgin svgmove svgout switch tau text time to true tuple type uncontrollable urgent
value void when while acosh asin cosh sin acos atanh cos tanh asinh atan sinh tan abs empty ln pop sign cbrt exp log
pow size ceil floor max round sqrt del fmt min scale bernoulli erlang lognormal triangle beta exponential normal
uniform binomial gamma poisson weibull constant geometric random and mod sample div not sub in or
""".split())

_SUPKINDS = {"plant": ComponentKind.PLANT, "requirement": ComponentKind.SPEC, "supervisor": ComponentKind.SUPERVISOR}
_WHY = {
    "disc": "discrete variables", "cont": "continuous variables", "alg": "algebraic variables",
    "input": "input variables", "const": "constants", "type": "type declarations", "enum": "enumerations",
    "func": "functions", "import": "imports", "namespace": "namespaces", "invariant": "invariants",
    "initial": "initialization predicates", "marked": "marker predicates", "monitor": "monitor events",
    "when": "guards", "do": "updates", "now": "urgent edges", "urgent": "urgent locations", "tau": "tau (silent) edges",
    "equation": "equations", "def": "component definitions", "svgfile": "SVG visualization",
    "svgcopy": "SVG visualization", "svgmove": "SVG visualization", "svgout": "SVG visualization",
    "svgin": "SVG visualization", "print": "print declarations", "printfile": "print declarations",
    "needs": "state/event exclusion invariants", "disables": "state/event exclusion invariants",
}
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


# -- tokens ------------------------------------------------------------------------------------------


@dataclass
class _Tok:
    kind: str  # "kw", "name", "sym", "num", "str", "eof"
    value: str
    line: int


def _tokens(text: str, err) -> list[_Tok]:
    bad = re.search(r"[^\x00-\x7f]", text)
    if bad:
        raise err(f"the character {bad.group()!r} is not ASCII (CIF files hold ASCII characters only)",
                  line=text.count("\n", 0, bad.start()) + 1)
    out = []
    i, n, line = 0, len(text), 1
    while i < n:
        c = text[i]
        if c == "\n":
            line += 1
            i += 1
            continue
        if c in " \t\r\f":
            i += 1
            continue
        if ord(c) > 127:
            raise err(f"the character {c!r} is not ASCII (CIF files hold ASCII characters only)", line=line)
        if text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        if text.startswith("/*", i):
            j = text.find("*/", i + 2)
            if j < 0:
                raise err("a /* comment is not closed", line=line)
            line += text.count("\n", i, j)
            i = j + 2
            continue
        if c == "$" or c.isalpha() or c == "_":
            m = re.compile(r"\$?[A-Za-z_][A-Za-z0-9_]*(?:\.\$?[A-Za-z_][A-Za-z0-9_]*)*").match(text, i)
            if not m:
                raise err(f"malformed name at {text[i:i + 20]!r}", line=line)
            word = m.group()
            i = m.end()
            if "." not in word and not word.startswith("$") and word in KEYWORDS:
                out.append(_Tok("kw", word, line))
            else:
                out.append(_Tok("name", word, line))
            continue
        if c.isdigit():
            m = re.compile(r"[0-9]+(\.[0-9]+)?([eE][-+]?[0-9]+)?").match(text, i)
            out.append(_Tok("num", m.group(), line))
            i = m.end()
            continue
        if c == '"':
            j = i + 1
            while j < n and text[j] != '"' and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            if j >= n or text[j] != '"':
                raise err("a string literal is not closed on its line", line=line)
            out.append(_Tok("str", text[i:j + 1], line))
            i = j + 1
            continue
        two = text[i:i + 2]
        if two in (":=", "<=", ">=", "!=", "=>", "..", "::"):
            out.append(_Tok("sym", two, line))
            i += 2
            continue
        out.append(_Tok("sym", c, line))
        i += 1
    out.append(_Tok("eof", "", line))
    return out


def _unescape(name: str) -> list[str]:
    return [p[1:] if p.startswith("$") else p for p in name.split(".")]


# -- syntax tree -----------------------------------------------------------------------------------------


@dataclass
class _Scope:
    name: str
    kind: str  # "group", "automaton", "root"
    line: int
    parent: "_Scope | None" = None
    children: dict = field(default_factory=dict)  # name -> _Scope or ("event", kind, line)
    # automaton only
    supkind: ComponentKind | None = None
    alphabet: list | None = None  # [(parts, line)] or None
    locations: list = field(default_factory=list)  # [(name, line, initial, marked, edges)]

    def path(self) -> list[str]:
        out, s = [], self
        while s is not None and s.kind != "root":
            out.append(s.name)
            s = s.parent
        return out[::-1]


class _Parser:
    def __init__(self, toks: list[_Tok], err):
        self.toks = toks
        self.k = 0
        self.err = err

    def peek(self, d=0) -> _Tok:
        return self.toks[min(self.k + d, len(self.toks) - 1)]

    def next(self) -> _Tok:
        t = self.toks[self.k]
        if t.kind != "eof":
            self.k += 1
        return t

    def expect(self, value, what=None) -> _Tok:
        t = self.next()
        if t.value != value or t.kind not in ("sym", "kw"):
            raise self.err(f"expected '{value}'{' ' + what if what else ''}, got {self.show(t)}", line=t.line)
        return t

    @staticmethod
    def show(t: _Tok) -> str:
        return "the end of the file" if t.kind == "eof" else f"'{t.value}'"

    def outside(self, t: _Tok, what: str | None = None):
        why = what or _WHY.get(t.value)
        if why is None:
            why = f"'{t.value}'"
        return self.err(f"{why} {'are' if not why.startswith(chr(39)) else 'is'} outside the CIF subset this reader "
                        "takes (plain automata: events, locations with initial and marked, edges with goto, groups)",
                        line=t.line, cls=UnsupportedError)

    def name(self, what: str) -> _Tok:
        t = self.next()
        if t.kind != "name":
            if t.kind == "kw":
                raise self.err(f"expected {what}, got the keyword '{t.value}' (escape it as ${t.value})", line=t.line)
            raise self.err(f"expected {what}, got {self.show(t)}", line=t.line)
        return t

    def ident(self, what: str) -> _Tok:
        t = self.name(what)
        if "." in t.value:
            raise self.err(f"expected {what} (an identifier), got the qualified name '{t.value}'", line=t.line)
        return t

    def names(self, what: str) -> list[_Tok]:
        out = [self.name(what)]
        while self.peek().value == "," and self.peek().kind == "sym":
            self.next()
            out.append(self.name(what))
        return out

    # declarations ---------------------------------------------------------------------------------

    def body(self, scope: _Scope, depth: int, closing: str | None):
        while True:
            t = self.peek()
            if t.kind == "eof":
                if closing:
                    raise self.err(f"'{scope.kind} {scope.name}' is not closed by 'end'", line=scope.line)
                return
            if t.kind == "kw" and t.value == "end":
                if not closing:
                    raise self.err("'end' without a group or automaton to close", line=t.line)
                self.next()
                return
            self.decl(scope, depth)

    def _add(self, scope: _Scope, name: str, item, line):
        if name in scope.children:
            raise self.err(f"'{name}' is declared twice in {self.where(scope)}", line=line)
        scope.children[name] = item

    @staticmethod
    def where(scope: _Scope) -> str:
        return "the top level" if scope.kind == "root" else f"{scope.kind} '{'.'.join(scope.path())}'"

    def event_decl(self, scope: _Scope, kind: EventKind | None, first: _Tok):
        if self.peek().kind == "kw" and self.peek().value == "event":
            self.next()
        nxt = self.peek()
        if nxt.kind == "kw" or (nxt.kind == "sym" and nxt.value in "([{"):
            raise self.outside(nxt, "channels (typed events)")
        toks = [self.ident("an event name")]
        while self.peek().value == ",":
            self.next()
            toks.append(self.ident("an event name"))
        self.expect(";", "after the event declaration")
        for t in toks:
            if kind is None:
                raise self.err(f"event '{t.value[1:] if t.value.startswith('$') else t.value}' is declared without "
                               "controllability: declare it controllable or uncontrollable (a verifier event is one "
                               "or the other)", line=t.line)
            self._add(scope, _unescape(t.value)[0], ("event", kind, t.line), t.line)

    def decl(self, scope: _Scope, depth: int):
        t = self.next()
        if t.kind == "sym" and t.value == "@":
            raise self.outside(t, "annotations")
        if t.kind == "kw" and t.value in ("controllable", "uncontrollable"):
            self.event_decl(scope, EventKind.CONTROLLABLE if t.value == "controllable" else EventKind.UNCONTROLLABLE, t)
            return
        if t.kind == "kw" and t.value == "event":
            self.event_decl(scope, None, t)
            return
        if scope.kind == "automaton":
            if t.kind == "kw" and t.value == "alphabet":
                if scope.alphabet is not None:
                    raise self.err("a second 'alphabet' declaration", line=t.line)
                scope.alphabet = []
                if self.peek().value != ";":
                    scope.alphabet = [(_unescape(n.value), n.line) for n in self.names("an event name")]
                self.expect(";", "after the alphabet")
                return
            if t.kind == "kw" and t.value == "location":
                self.location(scope, t)
                return
            raise self.outside(t) if t.kind == "kw" else self.err(
                f"expected a declaration or a location in automaton '{scope.name}', got {self.show(t)}", line=t.line)
        if t.kind == "kw" and t.value == "group":
            if self.peek().value == "def":
                raise self.outside(self.peek())
            name = self.ident("a group name")
            self.expect(":", f"after 'group {name.value}'")
            if depth >= MAX_DEPTH:
                raise self.err(f"groups nested more than {MAX_DEPTH} deep", line=t.line)
            g = _Scope(_unescape(name.value)[0], "group", t.line, scope)
            self._add(scope, g.name, g, name.line)
            self.body(g, depth + 1, "end")
            return
        if t.kind == "kw" and (t.value in _SUPKINDS or t.value == "automaton"):
            supkind = _SUPKINDS.get(t.value)
            if supkind is not None and self.peek().kind == "kw" and self.peek().value == "automaton":
                self.next()
            nxt = self.peek()
            if nxt.kind == "kw":
                raise self.outside(nxt)
            if nxt.kind == "name" and self.peek(1).value != ":":
                raise self.outside(self.peek(1) if self.peek(1).kind == "kw" else t,
                                   None if self.peek(1).kind == "kw" else "state/event exclusion invariants")
            name = self.ident("an automaton name")
            self.expect(":", f"after the automaton name '{name.value}'")
            a = _Scope(_unescape(name.value)[0], "automaton", t.line, scope, supkind=supkind)
            self._add(scope, a.name, a, name.line)
            self.body(a, depth + 1, "end")
            if not a.locations:
                raise self.err(f"automaton '{a.name}' has no locations", line=a.line)
            return
        if t.kind == "name" and self.peek().value == ":":
            raise self.outside(t, "component instantiations")
        if t.kind == "kw":
            raise self.outside(t)
        raise self.err(f"expected a declaration, got {self.show(t)}", line=t.line)

    def location(self, aut: _Scope, loc_tok: _Tok):
        name, line = "_", loc_tok.line
        nameless = True
        if self.peek().kind == "name":
            t = self.ident("a location name")
            name, line, nameless = _unescape(t.value)[0], t.line, False
        initial = marked = False
        edges = []
        if self.peek().value == ";":
            self.next()
        else:
            self.expect(":", "after the location")
            while True:
                t = self.peek()
                if t.kind != "kw" or t.value in ("location", "end") or t.kind == "eof":
                    break
                self.next()
                if t.value in ("initial", "marked"):
                    if self.peek().value != ";":
                        raise self.outside(t)
                    self.next()
                    if t.value == "initial":
                        initial = True
                    else:
                        marked = True
                elif t.value == "edge":
                    edges.append(self.edge(t))
                elif t.value in ("controllable", "uncontrollable", "event", "alphabet"):
                    raise self.err(f"'{t.value}' declarations come before the locations", line=t.line)
                else:
                    raise self.outside(t)
            if self.peek().kind not in ("kw", "eof"):
                t = self.peek()
                raise self.err(f"expected initial, marked, edge, another location or 'end', got {self.show(t)}",
                               line=t.line)
        if nameless and aut.locations:
            raise self.err("a nameless location in an automaton of several locations", line=line)
        if any(x[0] == name for x in aut.locations):
            raise self.err(f"location '{name}' is declared twice", line=line)
        if aut.locations and aut.locations[0][5]:
            raise self.err("a nameless location in an automaton of several locations", line=aut.locations[0][1])
        aut.locations.append((name, line, initial, marked, edges, nameless))

    def edge(self, t: _Tok):
        evs = []
        while True:
            e = self.peek()
            if e.kind == "kw":
                raise self.outside(e)
            e = self.name("an event name")
            if self.peek().value in ("!", "?"):
                raise self.outside(self.peek(), "channel communications (! and ?)")
            evs.append((_unescape(e.value), e.line))
            if self.peek().value != ",":
                break
            self.next()
        target = None
        nxt = self.peek()
        if nxt.kind == "kw" and nxt.value == "goto":
            self.next()
            tt = self.ident("a target location")
            target = (_unescape(tt.value)[0], tt.line)
            nxt = self.peek()
        if nxt.kind == "kw" and nxt.value in ("when", "do", "now"):
            raise self.outside(nxt)
        if nxt.value != ";":
            raise self.err(f"expected ';' after the edge, got {self.show(nxt)}", line=nxt.line)
        self.next()
        return evs, target, t.line


# -- semantics -------------------------------------------------------------------------------------------


def _resolve(scope: _Scope, parts: list[str]):
    """The declaration ``parts`` names, seen from ``scope`` (CIF: innermost scope holding the first part)."""
    s = scope
    while s is not None and parts[0] not in s.children:
        s = s.parent
    if s is None:
        return None, None
    item, owner = s.children[parts[0]], s
    for p in parts[1:]:
        if not isinstance(item, _Scope) or p not in item.children:
            return None, None
        owner, item = item, item.children[p]
    return item, owner


def _full(owner: _Scope, name: str) -> str:
    return ".".join(owner.path() + [name])


def read_cif(path: str | Path, data: bytes | None = None, *, warnings: list | None = None) -> Model:
    """Read the plain-automata subset of a CIF specification.

    Raises
    ------
    ModelError
        Syntax errors, unknown names, an event without controllability, an
        automaton without an initial location; the message names the line.
    UnsupportedError
        A construct outside the subset (named, with its line), several initial
        locations, nondeterminism.
    """
    path = str(path)
    err = located_error(path)
    if data is None:
        data = _text.read_bytes(path, "CIF file", error=err)
    text = _text.decode_text(data, path, "CIF file", error=err)
    root = _Scope("", "root", 1)
    _Parser(_tokens(text, err), err).body(root, 0, None)
    table = EventTable(err)
    comps = []
    lines = {}

    def walk(scope: _Scope):
        for item in scope.children.values():
            if isinstance(item, _Scope):
                if item.kind == "automaton":
                    comps.append(automaton(item))
                else:
                    walk(item)

    def event_of(aut: _Scope, parts, line):
        item, owner = _resolve(aut, parts)
        if item is None:
            raise err(f"unknown event '{'.'.join(parts)}'", line=line, automaton=".".join(aut.path()))
        if isinstance(item, _Scope) or item[0] != "event":
            raise err(f"'{'.'.join(parts)}' is a {item.kind if isinstance(item, _Scope) else 'declaration'}, "
                      "not an event", line=line, automaton=".".join(aut.path()))
        full = _full(owner, parts[-1])
        return table.add(full, item[1], True, where=f"(declared at line {item[2]})", line=item[2])

    def automaton(aut: _Scope):
        name = ".".join(aut.path())
        lines[name] = aut.line
        locs = aut.locations
        index = {loc[0]: i for i, loc in enumerate(locs)}
        inits = [i for i, loc in enumerate(locs) if loc[2]]
        if len(inits) != 1:
            if not inits:
                raise err("no initial location", line=aut.line, automaton=name)
            raise err(f"{len(inits)} initial locations ({', '.join(locs[i][0] for i in inits[:4])}); exactly one "
                      "is required", line=aut.line, automaton=name, cls=UnsupportedError)
        order: dict[str, Event] = {}
        trans = []
        for i, (lname, lline, _, _, edges, _) in enumerate(locs):
            for evs, target, eline in edges:
                if target is None:
                    t = i
                else:
                    t = index.get(target[0])
                    if t is None:
                        raise err(f"edge to unknown location '{target[0]}'", line=target[1], automaton=name)
                for parts, line in evs:
                    e = event_of(aut, parts, line)
                    order.setdefault(e.name, e)
                    trans.append((i, e.name, t, line))
        if aut.alphabet is not None:
            alpha: dict[str, Event] = {}
            for parts, line in aut.alphabet:
                e = event_of(aut, parts, line)
                if e.name in alpha:
                    raise err(f"event '{e.name}' is listed twice in the alphabet", line=line, automaton=name)
                alpha[e.name] = e
            missing = [n for n in order if n not in alpha]
            if missing:
                line = next(ln for _, n, _, ln in trans if n == missing[0])
                raise err(f"event '{missing[0]}' labels an edge but is not in the automaton's alphabet", line=line,
                          automaton=name)
            order = alpha
        kind = aut.supkind or ComponentKind.PROPERTY
        return build_automaton(name, kind, list(order.values()), [loc[0] for loc in locs], inits[0], trans,
                               [loc[3] for loc in locs], err)

    walk(root)
    if not comps:
        raise err("the specification holds no automaton", line=1)
    events = dict(table.events)
    for scope_events in _all_events(root):
        full, kind, line = scope_events
        if full not in events:
            events[full] = Event(full, kind)
    events[MARKING] = Event(MARKING, EventKind.PROPOSITION)
    return Model(Path(path).stem, events, tuple(comps), source=path, lines=lines)


def _all_events(scope: _Scope):
    for name, item in scope.children.items():
        if isinstance(item, _Scope):
            yield from _all_events(item)
        else:
            yield _full(scope, name), item[1], item[2]


# -- writer ----------------------------------------------------------------------------------------------


def _is_ident(p: str) -> bool:
    return bool(_IDENT.fullmatch(p))


def _flat(name: str) -> str:
    s = re.sub(r"[^A-Za-z0-9_]", "_", name) or "_"
    return "_" + s if s[0].isdigit() else s


def _esc(p: str) -> str:
    return "$" + p if p in KEYWORDS else p


class _Tree:
    def __init__(self):
        self.root = _Scope("", "root", 0)

    def insert(self, parts: list[str], kind: str, payload) -> list[str] | None:
        """Place ``payload`` at ``parts``; None if the place is taken or not allowed (the caller flattens)."""
        s = self.root
        for k, p in enumerate(parts[:-1]):
            nxt = s.children.get(p)
            if nxt is None:
                nxt = _Scope(p, "group", 0, s)
                s.children[p] = nxt
            if not isinstance(nxt, _Scope):
                return None
            if nxt.kind == "automaton" and (kind == "automaton" or k != len(parts) - 2):
                return None  # automata hold events only, and no groups
            s = nxt
        if parts[-1] in s.children:
            return None
        if kind == "automaton":
            node = _Scope(parts[-1], "automaton", 0, s)
            node.locations = payload
            s.children[parts[-1]] = node
        else:
            s.children[parts[-1]] = ("event", payload, 0)
        return parts


def cif_bytes(model: Model) -> tuple[bytes, Notes]:
    """``model`` as a CIF specification, and the notes (renamed names, what CIF cannot express)."""
    notes = Notes()
    events: dict[str, Event] = {}
    for e in model.events.values():
        if not e.is_proposition:
            events[e.name] = e
    for a in model.components:
        for e in a.events:
            events.setdefault(e.name, e)
    tree = _Tree()
    comp_path: dict[str, list[str]] = {}
    ev_path: dict[str, list[str]] = {}
    flat_taken: set[str] = set()

    def place(name, kind, payload):
        parts = name.split(".")
        if all(_is_ident(p) for p in parts):
            got = tree.insert(parts, kind, payload)
            if got is not None:
                return got
        base = _flat(name)
        while True:
            cand = unique_name(base, flat_taken)
            if cand not in tree.root.children:
                break
        got = tree.insert([cand], kind, payload)
        assert got is not None
        return got

    for a in model.components:
        comp_path[a.name] = place(a.name, "automaton", a)
    for e in events.values():
        ev_path[e.name] = place(e.name, "event", e)
    for name, p in comp_path.items():
        notes.components[name] = ".".join(p)
    for name, p in ev_path.items():
        notes.events[name] = ".".join(p)
    notes.renamed_summary("automaton names", notes.components, "CIF names are identifiers, or dotted paths of them")
    notes.renamed_summary("event names", notes.events, "CIF names are identifiers, or dotted paths of them")
    if any(not e.observable for e in events.values()):
        notes.warn("CIF has no observability: the unobservable events are written as observable ones")
    state_renames = []
    for a in model.components:
        smap = rename_all(a.states, _is_ident, _flat)
        notes.states[a.name] = smap
        state_renames += [(a.name, o, n) for o, n in smap.items() if o != n]
        if a.propositions:
            notes.warn(f"CIF automata have one marking: the propositions {', '.join(sorted(a.propositions))} of "
                       f"'{a.name}' are not written")
        if a.kind is ComponentKind.PROPERTY:
            notes.warn(f"CIF has no property automata: '{a.name}' is written as an automaton without a supervisory "
                       "kind (which this reader reads back as a property)")
    if state_renames:
        shown = ", ".join(f"'{o}' -> '{n}' in '{c}'" for c, o, n in state_renames[:3])
        notes.warn(f"{len(state_renames)} location names renamed (CIF names are identifiers): {shown}"
                   + (f" and {len(state_renames) - 3} more" if len(state_renames) > 3 else ""))

    def ref(scope: _Scope, target: list[str]) -> str:
        for k in range(len(target) - 1, -1, -1):
            cand = target[k:]
            item, owner = _resolve(scope, cand)
            if item is not None and owner.path() + [cand[-1]] == target:
                return ".".join(_esc(p) for p in cand)
        raise ModelError(f"cannot name the event '{'.'.join(target)}' from '{'.'.join(scope.path())}' in CIF "
                         "(a name shadows it)")

    out = [f"// {model.name}: written by verifier\n"]

    def emit(scope: _Scope, indent: str):
        evs = [(n, item[1]) for n, item in scope.children.items() if not isinstance(item, _Scope)]
        for kind in (EventKind.CONTROLLABLE, EventKind.UNCONTROLLABLE):
            names = [_esc(n) for n, e in evs if e.kind is kind]
            if names:
                word = "controllable" if kind is EventKind.CONTROLLABLE else "uncontrollable"
                out.append(f"{indent}{word} {', '.join(names)};\n")
        for n, item in scope.children.items():
            if not isinstance(item, _Scope):
                continue
            if item.kind == "group":
                out.append(f"\n{indent}group {_esc(n)}:\n")
                emit(item, indent + "  ")
                out.append(f"{indent}end\n")
                continue
            a = item.locations
            word = {ComponentKind.PLANT: "plant automaton", ComponentKind.SPEC: "requirement automaton",
                    ComponentKind.SUPERVISOR: "supervisor automaton", ComponentKind.PROPERTY: "automaton"}[a.kind]
            out.append(f"\n{indent}{word} {_esc(n)}:\n")
            inner = indent + "  "
            local = [(m, x[1]) for m, x in item.children.items() if not isinstance(x, _Scope)]
            for kind in (EventKind.CONTROLLABLE, EventKind.UNCONTROLLABLE):
                names = [_esc(m) for m, e in local if e.kind is kind]
                if names:
                    out.append(f"{inner}{'controllable' if kind is EventKind.CONTROLLABLE else 'uncontrollable'} "
                               f"{', '.join(names)};\n")
            used = {j for _, j, _ in a.transitions()}
            if len(used) != a.n_events:
                out.append(f"{inner}alphabet {', '.join(ref(item, ev_path[e.name]) for e in a.events)};\n"
                           if a.n_events else f"{inner}alphabet;\n")
            smap = notes.states[a.name]
            for i in range(a.n_states):
                out.append(f"{inner}location {_esc(smap[a.states[i]])}:\n")
                if i == a.initial:
                    out.append(f"{inner}  initial;\n")
                if a.marked[i]:
                    out.append(f"{inner}  marked;\n")
                targets: dict[int, list[str]] = {}
                for j in range(a.n_events):
                    t = int(a.delta[i, j])
                    if t >= 0:
                        targets.setdefault(t, []).append(ref(item, ev_path[a.events[j].name]))
                for t, names in targets.items():
                    out.append(f"{inner}  edge {', '.join(names)}" + ("" if t == i else f" goto {_esc(smap[a.states[t]])}")
                               + ";\n")
            out.append(f"{indent}end\n")

    emit(tree.root, "")
    return "".join(out).encode("ascii", errors="replace"), notes
