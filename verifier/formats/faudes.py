"""libFAUDES generator files (``.gen``): reader and writer.

Format
------
libFAUDES (Moor, Schmidt et al., FAU Erlangen; https://fgdes.tf.fau.de/faudes)
stores a generator in its *token format*, documented with the library
("Token IO", ``cfl_tokenreader``; the generator sections in
``vGenerator::DoRead``).  This module follows the sources of libFAUDES 2.34
(the ``faudes`` Python package 2.34, which the tests use as the oracle)::

    <Generator name="machine" ftype="System">
    <Alphabet>
    start +C+    finish    repair +C+    fault +o+
    </Alphabet>
    <States>
    idle  busy  "3"
    </States>
    <TransRel>
    idle start busy
    busy finish idle
    </TransRel>
    <InitStates> idle </InitStates>
    <MarkedStates> idle </MarkedStates>
    </Generator>

Tokens
    Separated by white space; ``%`` starts a comment to the end of the line;
    a name is a bare word or quoted with ``"`` or ``'`` (the entities
    ``&amp; &quot; &apos; &lt; &gt;`` decoded); ``+...+`` is an option
    (event flags); ``0x...`` a hexadecimal integer (event flags as a bit
    word); ``<Tag attr="v">``, ``</Tag>`` and ``<Tag/>`` are sections.  A bare
    decimal number in a state position is a state *index* (libFAUDES states
    are integers; names are optional), a quoted one is a name.
Events
    The option after an event name sets its flags: ``C``/``c`` controllable
    or not, ``O``/``o`` observable or not, ``F``/``f`` forcible, ``A``/``a``
    high/low level; the default is uncontrollable and observable (libFAUDES'
    ``AttributeCFlags``).  The hex form is the same word (bit 0x01
    controllable, 0x02 observable).  Forcibility and the abstraction flag
    have no counterpart in the verifier: they are reported as warnings.
States
    ``<States>`` lists names, indices, ``name#index`` (an explicit index, as
    libFAUDES 2.20j and later write when indices have gaps) and
    ``<Consecutive> a b </Consecutive>`` blocks of anonymous states.  A
    state without a name is named by its index.  As libFAUDES does, a file
    without ``<States>`` (or ``<Alphabet>``) takes its states (events) from
    ``<TransRel>``.  ``<InitStates>`` must hold exactly one state (the
    verifier's automata have one initial state; libFAUDES' empty generator,
    which its ``SupCon`` returns for an empty supervisor, has none and is
    refused as such); ``<MarkedStates>`` is the marking.
XML form
    libFAUDES also writes generators as XML (``XWrite``): ``<Alphabet>`` of
    ``<Event name="a"><Controllable/></Event>``, ``<StateSet>`` of ``<State
    id="1" name="q0"><Initial/><Marked/></State>``, ``<TransitionRelation>``
    of ``<Transition x1="1" event="a" x2="2"/>``.  Both forms are read; the
    XML declaration and an external ``<!DOCTYPE ... SYSTEM "...">`` (which
    libFAUDES writes) are skipped and never loaded; a DOCTYPE with an
    internal subset (``[...]``, where entities are declared) is refused.
Vectors: a model of several automata
    A ``<GeneratorVector>`` or ``<SystemVector>`` (libFAUDES'
    ``GeneratorVector::Write``) holds one ``<Generator>`` per component, or
    file names of ``.gen`` files relative to the vector file's folder (as
    libFAUDES allows).  This is how a model of several automata is one
    ``.gen`` file; a folder of ``.gen`` files is a model too
    (:func:`verifier.formats.io.read_model` of a directory).
Kinds
    libFAUDES generators have no component kind.  The writer records the kind
    in a comment ``% verifier kind: spec`` right after the ``<Generator>``
    tag, which libFAUDES ignores; the reader honours that comment and
    otherwise reads every generator as a plant (select the specifications of
    such a model with ``--specs`` on the command line).
Plain generators
    A generator written by a plain ``faudes.Generator`` (``ftype="Generator"``,
    no flags in the file) carries no controllability: its events take the
    kind another generator of the model declares, else uncontrollable (the
    libFAUDES default).

Writing
    Names libFAUDES cannot take as symbols (white space, ``"``, ``#``,
    characters outside printable ASCII: ``SymbolTable::ValidSymbol``) are
    changed (``_``) and reported; propositions other than the marking are
    reported as lost; a model of one component is written as a
    ``<Generator>``, of several as a ``<SystemVector>``.

Limitations
    Nondeterministic generators (two targets for one state and event) and
    several initial states are refused (:class:`~verifier.errors.UnsupportedError`);
    state and transition attributes of libFAUDES' derived generator types
    (``hiosys``, ``timed`` ...) are refused, with their line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import UnsupportedError
from ..model.automaton import MARKING, ComponentKind, Event, EventKind
from ..model.model import Model
from . import text as _text
from .sniff import FAUDES_ROOTS, looks_like_faudes  # re-exported
from .common import (MAX_ELEMENTS, EventTable, Notes, build_automaton, kind_word, located_error, parse_count,
                     rename_all, unique_name)

__all__ = ["read_faudes", "faudes_bytes", "looks_like_faudes"]

_KINDS = {"plant": ComponentKind.PLANT, "spec": ComponentKind.SPEC, "specification": ComponentKind.SPEC,
          "supervisor": ComponentKind.SUPERVISOR, "property": ComponentKind.PROPERTY}
_ENTITIES = {"&amp;": "&", "&quot;": '"', "&apos;": "'", "&lt;": "<", "&gt;": ">"}
_KIND_COMMENT = re.compile(r"%\s*verifier kind:\s*(\S+)\s*$")


# -- tokens ------------------------------------------------------------------------------------------


@dataclass
class _Tok:
    kind: str  # "begin", "end", "empty", "string", "option"
    value: str
    line: int
    quoted: bool = False
    attrs: dict = field(default_factory=dict)

    def is_begin(self, *names):
        return self.kind in ("begin", "empty") and (not names or self.value in names)

    def describe(self) -> str:
        if self.kind == "begin":
            return f"<{self.value}>"
        if self.kind == "end":
            return f"</{self.value}>"
        if self.kind == "empty":
            return f"<{self.value}/>"
        if self.kind == "option":
            return f"+{self.value}+"
        return f"'{self.value}'"


def _decode(s: str) -> str:
    if "&" not in s:
        return s
    return re.sub(r"&\w+;", lambda m: _ENTITIES.get(m.group(), m.group()), s)


class _Lexer:
    """libFAUDES tokens of ``text``, with their line; every malformed token is an error naming its line."""

    def __init__(self, text: str, err):
        self.text = text
        self.err = err
        self.i = 0
        self.line = 1
        self.kind_comments: list[tuple[int, str]] = []  # (line, kind word)
        self.peeked: _Tok | None = None

    def _skip_space(self):
        t, n = self.text, len(self.text)
        while self.i < n:
            c = t[self.i]
            if c == "\n":
                self.line += 1
                self.i += 1
            elif c.isspace() or ord(c) < 32:
                self.i += 1
            elif c == "%":
                j = t.find("\n", self.i)
                j = n if j < 0 else j
                m = _KIND_COMMENT.match(t[self.i:j].rstrip("\r"))
                if m:
                    self.kind_comments.append((self.line, m.group(1)))
                self.i = j
            else:
                break

    def peek(self) -> _Tok | None:
        if self.peeked is None:
            self.peeked = self._read()
        return self.peeked

    def next(self) -> _Tok | None:
        tok = self.peek()
        self.peeked = None
        return tok

    def _read(self) -> _Tok | None:
        while True:
            self._skip_space()
            t, n = self.text, len(self.text)
            if self.i >= n:
                return None
            c = t[self.i]
            line = self.line
            if c in "\"'":
                j = self.i + 1
                while j < n and t[j] != c:
                    if t[j] in "\n<>":
                        raise self.err("a quoted name runs to the end of the line (the closing quote is missing)",
                                       line=line)
                    j += 1
                if j >= n:
                    raise self.err("a quoted name is not closed", line=line)
                value = _decode(t[self.i + 1:j])
                self.i = j + 1
                return _Tok("string", value, line, quoted=True)
            if c == "+":
                j = t.find("+", self.i + 1)
                if j < 0 or "\n" in t[self.i:j]:
                    raise self.err("an option (+...+) is not closed on its line", line=line)
                value = t[self.i + 1:j]
                self.i = j + 1
                return _Tok("option", value, line)
            if c == "=":
                raise self.err("binary (=...=) data is not supported in generator files", line=line)
            if c == "<":
                tok = self._markup(line)
                if tok is None:
                    continue  # a comment, a processing instruction, an external DOCTYPE
                return tok
            if c == ">":
                raise self.err("unexpected '>'", line=line)
            j = self.i
            while j < n and not (t[j].isspace() or ord(t[j]) < 32 or t[j] in "<>"):
                j += 1
            value = _decode(t[self.i:j])
            self.i = j
            return _Tok("string", value, line)

    def _markup(self, line) -> _Tok | None:
        t, n = self.text, len(self.text)
        i = self.i
        if t.startswith("<!--", i):
            j = t.find("-->", i + 4)
            if j < 0:
                raise self.err("an XML comment is not closed", line=line)
            self.line += t.count("\n", i, j)
            self.i = j + 3
            return None
        if t.startswith("<?", i):
            j = t.find("?>", i + 2)
            if j < 0:
                raise self.err("a processing instruction (<?...?>) is not closed", line=line)
            self.line += t.count("\n", i, j)
            self.i = j + 2
            return None
        if t.startswith("<!", i):
            j = t.find(">", i)
            if j < 0:
                raise self.err("a <!...> declaration is not closed", line=line)
            body = t[i:j]
            if body.upper().startswith("<!DOCTYPE") and "[" not in body:
                self.line += t.count("\n", i, j)
                self.i = j + 1
                return None  # an external DTD, never loaded
            if body.upper().startswith("<!DOCTYPE"):
                raise self.err("the document declares a DTD with an internal subset (<!DOCTYPE ... [...]>); "
                               "DTDs and entity declarations are refused for safety", line=line)
            raise self.err(f"unsupported markup {body[:20]!r} (CDATA and declarations have no place in a generator)",
                           line=line)
        m = re.compile(r"<(/?)([A-Za-z_:][\w:.-]*)").match(t, i)
        if not m:
            raise self.err(f"malformed tag {t[i:i + 20]!r}", line=line)
        closing, name = m.group(1) == "/", m.group(2)
        j = m.end()
        attrs: dict[str, str] = {}
        while True:
            while j < n and t[j].isspace():
                if t[j] == "\n":
                    self.line += 1
                j += 1
            if j >= n:
                raise self.err(f"the tag <{name}> is not closed", line=line)
            if t[j] == ">":
                kind = "end" if closing else "begin"
                j += 1
                break
            if t.startswith("/>", j) and not closing:
                kind = "empty"
                j += 2
                break
            if closing:
                raise self.err(f"malformed closing tag </{name}>", line=line)
            am = re.compile(r"([A-Za-z_:][\w:.-]*)\s*=\s*(\"[^\"<>\n]*\"|'[^'<>\n]*'|[^\s\"'<>/]+)").match(t, j)
            if not am:
                raise self.err(f"malformed attribute in <{name}>", line=self.line)
            v = am.group(2)
            if v[0] in "\"'":
                v = v[1:-1]
            attrs[am.group(1)] = _decode(v)
            j = am.end()
        self.i = j
        return _Tok(kind, name, line, attrs=attrs)


# -- reader ------------------------------------------------------------------------------------------


@dataclass
class _Gen:
    name: str
    line: int
    typed: bool
    kind: ComponentKind
    events: list  # (name, flags or None, line)
    states: list  # names, in order
    by_index: dict
    by_name: dict
    trans: list  # (s, event name, t, line)
    init: list
    marked: list


class _Reader:
    def __init__(self, path: str, warnings: list | None):
        self.path = path
        self.err = located_error(path)
        self.warnings = warnings if warnings is not None else []

    # the document ---------------------------------------------------------------------------------

    def read(self, data: bytes) -> Model:
        gens = self.document(self.path, data, allow_vector=True)
        return self.model(gens)

    def document(self, path: str, data: bytes, *, allow_vector: bool) -> list[_Gen]:
        err = located_error(path)
        text = _text.decode_text(data, path, "libFAUDES file", error=err)
        lx = _Lexer(text, err)
        tok = lx.next()
        if tok is None:
            raise err("the file is empty: expected <Generator>", line=1)
        if not tok.is_begin(*FAUDES_ROOTS):
            raise err(f"expected <Generator> or <GeneratorVector>, got {tok.describe()}", line=tok.line)
        if tok.value == "Generator":
            gens = [self.generator(lx, tok, err)]
        else:
            if not allow_vector:
                raise err(f"a <{tok.value}> inside a vector: vectors do not nest", line=tok.line)
            gens = self.vector(lx, tok, err, path)
        extra = lx.next()
        if extra is not None:
            raise err(f"unexpected {extra.describe()} after the end of the document", line=extra.line)
        return gens

    def vector(self, lx: _Lexer, btag: _Tok, err, path: str) -> list[_Gen]:
        gens: list[_Gen] = []
        if btag.kind == "empty":
            raise err(f"<{btag.value}/> holds no generator", line=btag.line)
        while True:
            tok = lx.next()
            if tok is None:
                raise err(f"<{btag.value}> is not closed", line=btag.line)
            if tok.kind == "end" and tok.value == btag.value:
                break
            if tok.is_begin("Generator"):
                gens.append(self.generator(lx, tok, err))
            elif tok.kind == "string":
                ref = Path(path).parent / tok.value
                sub = str(ref)
                data = _text.read_bytes(sub, "generator file", error=located_error(sub))
                gens += self.document(sub, data, allow_vector=False)
            else:
                raise err(f"unexpected {tok.describe()} in <{btag.value}> (expected <Generator> or a file name)",
                          line=tok.line)
        if not gens:
            raise err(f"<{btag.value}> holds no generator", line=btag.line)
        return gens

    def generator(self, lx: _Lexer, btag: _Tok, err) -> _Gen:
        name = btag.attrs.get("name", "Generator")
        ftype = btag.attrs.get("ftype")
        comments_before = len(lx.kind_comments)
        g = _Gen(name, btag.line, ftype == "System", ComponentKind.PLANT, [], [], {}, {}, [], [], [])
        if btag.kind == "empty":
            raise err("<Generator/> is empty: it has no initial state", line=btag.line, automaton=name)
        tok = lx.peek()
        if tok is not None and tok.kind == "string" and tok.quoted:  # the pre-2.24 name token
            g.name = lx.next().value
        sections = []
        while True:
            tok = lx.next()
            if tok is None:
                raise err("<Generator> is not closed", line=btag.line, automaton=g.name)
            if tok.kind == "end" and tok.value == "Generator":
                break
            if not tok.is_begin():
                raise err(f"unexpected {tok.describe()} in <Generator> (expected a section)", line=tok.line,
                          automaton=g.name)
            sec = {"A": "Alphabet", "S": "States", "T": "TransRel", "I": "InitStates", "M": "MarkedStates"}.get(
                tok.value, tok.value)
            if sec in sections:
                raise err(f"two <{tok.value}> sections", line=tok.line, automaton=g.name)
            sections.append(sec)
            if sec == "Alphabet":
                self.alphabet(lx, tok, g, err)
            elif sec == "States":
                self.states(lx, tok, g, err)
            elif sec == "StateSet":
                self.xstates(lx, tok, g, err)
            elif sec == "TransRel":
                self.transrel(lx, tok, g, err)
            elif sec == "TransitionRelation":
                self.xtransrel(lx, tok, g, err)
            elif sec in ("InitStates", "MarkedStates"):
                target = g.init if sec == "InitStates" else g.marked
                self.stateset(lx, tok, g, target, err)
            else:
                raise err(f"unsupported section <{tok.value}> in <Generator> (the attributes of libFAUDES' derived "
                          "generator types have no counterpart here)", line=tok.line, automaton=g.name, cls=UnsupportedError)
        for line, word in lx.kind_comments[comments_before:]:
            k = _KINDS.get(word.lower())
            if k is None:
                raise err(f"'% verifier kind: {word}': the kind must be plant, spec, supervisor or property",
                          line=line, automaton=g.name)
            g.kind = k
        if "TransRel" not in sections and "TransitionRelation" not in sections and not g.states:
            raise err("the generator has no states", line=btag.line, automaton=g.name)
        return g

    # sections -------------------------------------------------------------------------------------------

    def _section_items(self, lx: _Lexer, btag: _Tok, err, automaton):
        """Tokens of a section up to its end tag (an empty tag: none)."""
        if btag.kind == "empty":
            return
        while True:
            tok = lx.next()
            if tok is None:
                raise err(f"<{btag.value}> is not closed", line=btag.line, automaton=automaton)
            if tok.kind == "end":
                if tok.value != btag.value:
                    raise err(f"</{tok.value}> closes <{btag.value}>", line=tok.line, automaton=automaton)
                return
            yield tok

    def alphabet(self, lx, btag, g: _Gen, err):
        seen = set()
        for tok in self._section_items(lx, btag, err, g.name):
            if tok.kind == "string":
                if tok.value in seen:
                    raise err(f"event '{tok.value}' listed twice", line=tok.line, automaton=g.name)
                seen.add(tok.value)
                flags = None
                nxt = lx.peek()
                if nxt is not None and nxt.kind == "option":
                    flags = self.option_flags(lx.next(), g, err)
                elif nxt is not None and nxt.kind == "string" and not nxt.quoted and re.fullmatch(r"0x[0-9a-fA-F]+",
                                                                                                  nxt.value):
                    lx.next()
                    flags = self.hex_flags(nxt, g, err)
                if flags is not None:
                    g.typed = True
                g.events.append((tok.value, flags, tok.line))
            elif tok.is_begin("Event"):
                name = tok.attrs.get("name")
                if not name:
                    raise err("<Event> without a name", line=tok.line, automaton=g.name)
                if name in seen:
                    raise err(f"event '{name}' listed twice", line=tok.line, automaton=g.name)
                seen.add(name)
                g.events.append((name, self.xevent_flags(lx, tok, g, err), tok.line))
            else:
                raise err(f"unexpected {tok.describe()} in <Alphabet>", line=tok.line, automaton=g.name)

    def option_flags(self, tok: _Tok, g, err) -> dict:
        flags = {}
        for ch in tok.value:
            if ch in "Cc":
                flags["controllable"] = ch == "C"
            elif ch in "Oo":
                flags["observable"] = ch == "O"
            elif ch in "Ff":
                flags["forcible"] = ch == "F"
            elif ch in "Aa":
                flags["abstraction"] = ch
            else:
                raise err(f"unknown event flag '{ch}' in +{tok.value}+ (libFAUDES knows C, O, F and A)",
                          line=tok.line, automaton=g.name)
        return flags

    def hex_flags(self, tok: _Tok, g, err) -> dict:
        if len(tok.value) > 18:
            raise err(f"the flag word {tok.value[:20]} is too long", line=tok.line, automaton=g.name)
        word = int(tok.value, 16)
        flags = {"controllable": bool(word & 0x01), "observable": bool(word & 0x02)}
        if word & 0x04:
            flags["forcible"] = True
        if word & ~0x0F:
            flags["other"] = word & ~0x0F
        return flags

    def xevent_flags(self, lx, btag, g, err) -> dict | None:
        if btag.kind == "empty":
            return None
        flags: dict = {}
        for tok in self._section_items(lx, btag, err, g.name):
            names = {"Controllable": "controllable", "Observable": "observable", "Forcible": "forcible"}
            if tok.is_begin(*names) or tok.is_begin("HighLevel", "LowLevel"):
                v = tok.attrs.get("value", "true").strip().lower()
                on = v not in ("0", "false")
                if tok.value in names:
                    flags[names[tok.value]] = on
                else:
                    flags["abstraction"] = tok.value
                if tok.kind == "begin":
                    end = lx.next()
                    if end is None or end.kind != "end" or end.value != tok.value:
                        raise err(f"<{tok.value}> is not closed", line=tok.line, automaton=g.name)
            else:
                raise err(f"unsupported event attribute {tok.describe()}", line=tok.line, automaton=g.name,
                          cls=UnsupportedError)
        g.typed = True
        return flags

    def _add_state(self, g: _Gen, name: str | None, index: int | None, line, err) -> int:
        if len(g.states) >= MAX_ELEMENTS:
            raise err(f"more than {MAX_ELEMENTS:,} states: over the reader's limit", line=line, automaton=g.name)
        if index is not None and index in g.by_index:
            raise err(f"state index {index} appears twice", line=line, automaton=g.name)
        if name is None:
            name = str(index)
            if name in g.by_name:
                name = f"#{index}"
        elif name in g.by_name:
            raise err(f"state '{name}' appears twice", line=line, automaton=g.name)
        k = len(g.states)
        g.states.append(name)
        g.by_name[name] = k
        if index is None:
            index = k + 1
            while index in g.by_index:
                index += 1
        g.by_index[index] = k
        return k

    def _int(self, tok: _Tok, g, err, what="state index") -> int:
        return parse_count(tok.value, lambda r, line=None: err(r, line=line, automaton=g.name), what, line=tok.line)

    def states(self, lx, btag, g: _Gen, err):
        for tok in self._section_items(lx, btag, err, g.name):
            if tok.kind == "string" and not tok.quoted and tok.value.isdigit():
                self._add_state(g, None, self._int(tok, g, err), tok.line, err)
            elif tok.kind == "string":
                name, index = tok.value, None
                if "#" in name:
                    name, _, suffix = name.partition("#")
                    index = parse_count(suffix, lambda r, line=None: err(r, line=line, automaton=g.name),
                                        "the index after '#'", line=tok.line)
                self._add_state(g, name, index, tok.line, err)
            elif tok.is_begin("Consecutive"):
                lo, hi = self.consecutive(lx, tok, g, err)
                if hi - lo + 1 + len(g.states) > MAX_ELEMENTS:
                    raise err(f"<Consecutive> {lo} {hi}: more than {MAX_ELEMENTS:,} states", line=tok.line,
                              automaton=g.name)
                for idx in range(lo, hi + 1):
                    self._add_state(g, None, idx, tok.line, err)
            elif tok.kind == "option":
                raise err(f"state attributes ({tok.describe()}) are not supported", line=tok.line,
                          automaton=g.name, cls=UnsupportedError)
            else:
                raise err(f"unexpected {tok.describe()} in <States>", line=tok.line, automaton=g.name)

    def consecutive(self, lx, btag, g, err) -> tuple[int, int]:
        if btag.kind == "empty":
            a, b = btag.attrs.get("from", ""), btag.attrs.get("to", "")
            lo = parse_count(a, lambda r, line=None: err(r, line=line, automaton=g.name), "'from'", line=btag.line)
            hi = parse_count(b, lambda r, line=None: err(r, line=line, automaton=g.name), "'to'", line=btag.line)
        else:
            items = list(self._section_items(lx, btag, err, g.name))
            if len(items) != 2 or any(t.kind != "string" or t.quoted for t in items):
                raise err("<Consecutive> must hold two state indices", line=btag.line, automaton=g.name)
            lo, hi = (self._int(t, g, err) for t in items)
        if lo == 0 or hi < lo:
            raise err(f"invalid range of consecutive states {lo} .. {hi}", line=btag.line, automaton=g.name)
        return lo, hi

    def xstates(self, lx, btag, g: _Gen, err):
        for tok in self._section_items(lx, btag, err, g.name):
            if tok.is_begin("Consecutive"):
                lo, hi = self.consecutive(lx, tok, g, err)
                for idx in range(lo, hi + 1):
                    self._add_state(g, None, idx, tok.line, err)
                continue
            if not tok.is_begin("State"):
                raise err(f"unexpected {tok.describe()} in <StateSet>", line=tok.line, automaton=g.name)
            sid = tok.attrs.get("id")
            idx = None if sid is None else parse_count(sid, lambda r, line=None: err(r, line=line, automaton=g.name),
                                                       "state id", line=tok.line)
            k = self._add_state(g, tok.attrs.get("name"), idx, tok.line, err)
            if tok.kind == "begin":
                for sub in self._section_items(lx, tok, err, g.name):
                    if sub.is_begin("Initial", "Marked"):
                        if sub.attrs.get("value", "1").strip().lower() not in ("0", "false"):
                            (g.init if sub.value == "Initial" else g.marked).append((k, sub.line))
                        if sub.kind == "begin":
                            end = lx.next()
                            if end is None or end.kind != "end" or end.value != sub.value:
                                raise err(f"<{sub.value}> is not closed", line=sub.line, automaton=g.name)
                    else:
                        raise err(f"unsupported state attribute {sub.describe()}", line=sub.line, automaton=g.name,
                                  cls=UnsupportedError)

    def _state_ref(self, tok: _Tok, g: _Gen, err, *, create: bool) -> int:
        if tok.kind != "string":
            raise err(f"expected a state, got {tok.describe()}", line=tok.line, automaton=g.name)
        if not tok.quoted and tok.value.isdigit():
            idx = self._int(tok, g, err)
            if idx in g.by_index:
                return g.by_index[idx]
            if create:
                return self._add_state(g, None, idx, tok.line, err)
            raise err(f"unknown state index {idx}", line=tok.line, automaton=g.name)
        if tok.value in g.by_name:
            return g.by_name[tok.value]
        if create:
            return self._add_state(g, tok.value, None, tok.line, err)
        raise err(f"unknown state '{tok.value}'", line=tok.line, automaton=g.name)

    def transrel(self, lx, btag, g: _Gen, err):
        create_states = not g.states
        known = {e[0] for e in g.events}
        create_events = not known
        items = self._section_items(lx, btag, err, g.name)
        for x1 in items:
            ev = next(items, None)
            x2 = next(items, None)
            if ev is None or x2 is None:
                raise err("incomplete transition (expected: source event target)", line=x1.line, automaton=g.name)
            s = self._state_ref(x1, g, err, create=create_states)
            if ev.kind != "string":
                raise err(f"expected an event, got {ev.describe()}", line=ev.line, automaton=g.name)
            if ev.value not in known:
                if not create_events:
                    raise err(f"transition {x1.value} {ev.value} {x2.value}: event '{ev.value}' is not in the "
                              "alphabet", line=ev.line, automaton=g.name)
                known.add(ev.value)
                g.events.append((ev.value, None, ev.line))
            t = self._state_ref(x2, g, err, create=create_states)
            nxt = lx.peek()
            if nxt is not None and (nxt.kind in ("option", "begin", "empty")):
                raise err(f"transition attributes ({nxt.describe()}) are not supported", line=nxt.line,
                          automaton=g.name, cls=UnsupportedError)
            g.trans.append((s, ev.value, t, x1.line))

    def xtransrel(self, lx, btag, g: _Gen, err):
        known = {e[0] for e in g.events}
        for tok in self._section_items(lx, btag, err, g.name):
            if not tok.is_begin("Transition"):
                raise err(f"unexpected {tok.describe()} in <TransitionRelation>", line=tok.line, automaton=g.name)
            if tok.kind == "begin":
                raise err("transition attributes are not supported", line=tok.line, automaton=g.name,
                          cls=UnsupportedError)
            x1, ev, x2 = tok.attrs.get("x1"), tok.attrs.get("event"), tok.attrs.get("x2")
            if x1 is None or ev is None or x2 is None:
                raise err("<Transition> needs x1, event and x2", line=tok.line, automaton=g.name)
            if ev not in known:
                raise err(f"<Transition>: event '{ev}' is not in the alphabet", line=tok.line, automaton=g.name)
            ends = []
            for x in (x1, x2):
                idx = parse_count(x, lambda r, line=None: err(r, line=line, automaton=g.name), "state id",
                                  line=tok.line)
                if idx not in g.by_index:
                    raise err(f"<Transition>: unknown state id {idx}", line=tok.line, automaton=g.name)
                ends.append(g.by_index[idx])
            g.trans.append((ends[0], ev, ends[1], tok.line))

    def stateset(self, lx, btag, g: _Gen, target: list, err):
        for tok in self._section_items(lx, btag, err, g.name):
            if tok.is_begin("Consecutive"):
                lo, hi = self.consecutive(lx, tok, g, err)
                for idx in range(lo, hi + 1):
                    if idx not in g.by_index:
                        raise err(f"<Consecutive> {lo} {hi}: state index {idx} is not a state", line=tok.line,
                                  automaton=g.name)
                    target.append((g.by_index[idx], tok.line))
            elif tok.kind == "string":
                if "#" in tok.value:
                    raise err(f"'{tok.value}': no '#' index suffix is allowed outside <States>", line=tok.line,
                              automaton=g.name)
                target.append((self._state_ref(tok, g, err, create=False), tok.line))
            else:
                raise err(f"unexpected {tok.describe()} in <{btag.value}>", line=tok.line, automaton=g.name)

    # the model --------------------------------------------------------------------------------------

    def model(self, gens: list[_Gen]) -> Model:
        err = self.err
        kinds: dict[str, bool] = {}  # controllable, from typed generators
        for g in gens:
            if g.typed:
                for name, flags, line in g.events:
                    c = bool((flags or {}).get("controllable", False))
                    if name in kinds and kinds[name] != c:
                        raise err(f"event '{name}' is {'controllable' if c else 'uncontrollable'} here but "
                                  f"{'controllable' if kinds[name] else 'uncontrollable'} in another generator",
                                  line=line, automaton=g.name)
                    kinds[name] = c
        table = EventTable(lambda r, line=None, automaton=None: err(r, line=line, automaton=automaton))
        comps = []
        names: set[str] = set()
        lines = {}
        dropped = set()
        for g in gens:
            alphabet = []
            for name, flags, line in g.events:
                flags = flags or {}
                c = flags.get("controllable", kinds.get(name, False)) if g.typed else kinds.get(name, False)
                obs = flags.get("observable", True)
                for k in ("forcible", "abstraction", "other"):
                    if k in flags:
                        dropped.add(k)
                alphabet.append(table.add(name, EventKind.CONTROLLABLE if c else EventKind.UNCONTROLLABLE, obs,
                                          where=f"in generator '{g.name}' (line {line})", line=line,
                                          automaton=g.name))
            inits = sorted({k for k, _ in g.init})
            if len(inits) != 1:
                if not inits:
                    raise err("the generator has no initial state (<InitStates> is empty)", line=g.line,
                              automaton=g.name)
                which = ", ".join(f"'{g.states[k]}'" for k in inits[:4])
                raise err(f"{len(inits)} initial states ({which}); exactly one is required", line=g.line,
                          automaton=g.name, cls=UnsupportedError)
            marked = [False] * len(g.states)
            for k, _ in g.marked:
                marked[k] = True
            name = g.name
            if name in names:
                new = unique_name(name, names)
                self.warnings.append(f"two generators are named '{name}': the second one is read as '{new}'")
                name = new
            else:
                names.add(name)
            lines[name] = g.line
            comps.append(build_automaton(name, g.kind, alphabet, g.states, inits[0], g.trans, marked,
                                         lambda r, line=None, automaton=None, cls=None: err(
                                             r, line=line, automaton=automaton, cls=cls)))
        words = {"forcible": "forcible flags", "abstraction": "high/low-level flags", "other": "further flag bits"}
        for k in sorted(dropped):
            self.warnings.append(f"libFAUDES {words[k]} have no counterpart here and are ignored")
        events = dict(table.events)
        events[MARKING] = Event(MARKING, EventKind.PROPOSITION)
        model_name = gens[0].name if len(gens) == 1 else Path(self.path).stem
        return Model(model_name, events, tuple(comps), source=self.path, lines=lines)


def read_faudes(path: str | Path, data: bytes | None = None, *, warnings: list | None = None) -> Model:
    """Read a libFAUDES generator, or a vector of generators, from a ``.gen`` file.

    Parameters
    ----------
    path : str or Path
    data : bytes, optional
        The content, if already in memory.
    warnings : list, optional
        Receives a line for each thing read that has no counterpart here
        (forcible flags, renamed duplicate generators).

    Returns
    -------
    Model

    Raises
    ------
    ModelError
        Malformed tokens or sections, unknown states or events, no initial state.
    UnsupportedError
        Several initial states, nondeterminism, attributes of derived generator types.
    """
    path = str(path)
    if data is None:
        data = _text.read_bytes(path, "libFAUDES file", error=located_error(path))
    return _Reader(path, warnings).read(data)


# -- writer --------------------------------------------------------------------------------------------

_SPECIAL = {"true", "false", "True", "False", "inf", "+inf", "-inf"}


def _valid_symbol(name: str) -> bool:
    return bool(name) and all(33 <= ord(c) <= 126 and c not in '"#' for c in name)


def _symbol(name: str) -> str:
    s = "".join(c if 33 <= ord(c) <= 126 and c not in '"#' else "_" for c in name)
    return s or "_"


def _quote(name: str) -> str:
    esc = name.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    if not name[0].isalpha() or name in _SPECIAL or "'" in name[:1]:
        return f'"{esc}"'
    return esc


def _attr(value: str) -> str:
    return value.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;").replace(">", "&gt;")


def faudes_bytes(model: Model) -> tuple[bytes, Notes]:
    """``model`` as a libFAUDES ``.gen`` file (one ``<Generator>``, or a ``<SystemVector>``), and the notes."""
    notes = Notes()
    names = [e.name for e in model.events.values() if not e.is_proposition]
    names += [e.name for a in model.components for e in a.events]
    fixed = rename_all(names, _valid_symbol, _symbol)
    notes.events = fixed
    notes.renamed_summary("event names", fixed, "libFAUDES symbols are printable ASCII without blanks, '\"' or '#'")
    out = []
    several = len(model.components) > 1
    if several:
        out.append(f'<SystemVector name="{_attr(model.name)}">\n')
    state_renames = 0
    examples = []
    for a in model.components:
        smap = rename_all(a.states, _valid_symbol, _symbol)
        for old, new in smap.items():
            if new != old:
                state_renames += 1
                if len(examples) < 3:
                    examples.append(f"'{old}' -> '{new}' in '{a.name}'")
        notes.states[a.name] = smap
        notes.components[a.name] = a.name
        if a.propositions:
            notes.warn(f"libFAUDES generators have one marking: the propositions {', '.join(sorted(a.propositions))} "
                       f"of '{a.name}' are not written")
        out.append(f'<Generator name="{_attr(a.name)}" ftype="System">\n')
        out.append(f"% verifier kind: {kind_word(a.kind)}\n\n<Alphabet>\n")
        for e in a.events:
            flags = ("C" if e.controllable else "") + ("" if e.observable else "o")
            out.append(_quote(fixed[e.name]) + (f" +{flags}+" if flags else "") + "\n")
        out.append("</Alphabet>\n\n<States>\n")
        for s in a.states:
            out.append(_quote(smap[s]) + "\n")
        out.append("</States>\n\n<TransRel>\n")
        for s, e, t in a.transitions():
            out.append(f"{_quote(smap[a.states[s]])} {_quote(fixed[a.events[e].name])} {_quote(smap[a.states[t]])}\n")
        out.append("</TransRel>\n\n<InitStates>\n" + _quote(smap[a.states[a.initial]]) + "\n</InitStates>\n\n")
        out.append("<MarkedStates>\n")
        for i in range(a.n_states):
            if a.marked[i]:
                out.append(_quote(smap[a.states[i]]) + "\n")
        out.append("</MarkedStates>\n\n</Generator>\n")
    if several:
        out.append("</SystemVector>\n")
    if state_renames:
        notes.warn(f"{state_renames} state names renamed (libFAUDES symbols are printable ASCII without blanks, "
                   f"'\"' or '#'): {', '.join(examples)}")
    if any(a.kind is not ComponentKind.PLANT for a in model.components):
        notes.warn("libFAUDES generators have no kind: the kinds are kept in '% verifier kind:' comments, which "
                   "libFAUDES ignores (and does not write back)")
    return "".join(out).encode("utf-8"), notes
