"""Waters / Supremica module files (``.wmod``): reader and writer.

Format
------
Namespace ``http://waters.sourceforge.net/xsd/module`` (``ns2`` =
``.../xsd/base`` for comments).  A module has an ``EventDeclList`` of
``EventDecl`` (``Kind`` CONTROLLABLE / UNCONTROLLABLE / PROPOSITION,
``Observable``) and a ``ComponentList``.  A ``SimpleComponent`` (``Kind``
PLANT / SPEC / SUPERVISOR / PROPERTY) holds a ``Graph``:

* ``Graph/LabelBlock``: alphabet events that label no edge (blocked events);
* ``NodeList/SimpleNode`` (``Name``, ``Initial``) with an ``EventList`` of the
  propositions that hold there (``:accepting`` marks);
* ``EdgeList/Edge`` (``Source``, ``Target``) with a ``LabelBlock`` of events.

The component's alphabet is the set of events labelling its edges or listed in
its graph ``LabelBlock``; a proposition is in the alphabet when some node or
the graph ``LabelBlock`` names it.  A component whose alphabet lacks
``:accepting`` has every state marked (likewise for every proposition).

This module reads *flat* modules.  Parameterised constructs (ForeachComponent,
IndexedIdentifier, ConstantAlias, Instance, GroupNode, ...) and extended
finite automata (VariableComponent, GuardActionBlock) are refused with an
:class:`~verifier.errors.UnsupportedError` naming the construct and its line;
the Waters compatibility work extends the reader with a compiler for them.

The writer emits what Supremica's editor opens: declarations, components,
nodes with a circle layout, and edges (one per source/target pair, with all
their events in one label block).  Reading a written module gives automata
equal to the ones written (:meth:`Automaton.same_as`), with the one
normalisation that a component whose states are all marked is written without
``:accepting`` in its alphabet.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

from lxml import etree

from .automaton import MARKING, Automaton, ComponentKind, Event, EventKind
from .errors import ModelError, UnsupportedError
from .model import Model
from .xmlsafe import local_name, parse_xml

__all__ = ["read_wmod", "write_wmod", "wmod_bytes", "NS", "NS_BASE"]

NS = "http://waters.sourceforge.net/xsd/module"
NS_BASE = "http://waters.sourceforge.net/xsd/base"

_EVENT_KINDS = {
    "CONTROLLABLE": EventKind.CONTROLLABLE,
    "UNCONTROLLABLE": EventKind.UNCONTROLLABLE,
    "PROPOSITION": EventKind.PROPOSITION,
}
_COMPONENT_KINDS = {
    "PLANT": ComponentKind.PLANT,
    "SPEC": ComponentKind.SPEC,
    "SUPERVISOR": ComponentKind.SUPERVISOR,
    "PROPERTY": ComponentKind.PROPERTY,
}
_KIND_NAMES = {v: k for k, v in _COMPONENT_KINDS.items()}
_EVENT_KIND_NAMES = {v: k for k, v in _EVENT_KINDS.items()}

# Constructs of the Waters schema that the flat reader does not compile (yet).
_PARAMETERISED = {
    "ForeachComponent",
    "ForeachEvent",
    "ForeachEventAlias",
    "IndexedIdentifier",
    "QualifiedIdentifier",
    "ConstantAliasList",
    "ConstantAlias",
    "EventAliasList",
    "EventAlias",
    "Instance",
    "ParameterBinding",
    "RangeList",
    "GroupNode",
    "VariableComponent",
    "GuardActionBlock",
    "ModuleSequence",
    "BinaryExpression",
    "UnaryExpression",
    "EnumSetExpression",
}
_GEOMETRY = {
    "PointGeometry",
    "LabelGeometry",
    "SplineGeometry",
    "StartPointGeometry",
    "EndPointGeometry",
    "InitialArrowGeometry",
    "BoxGeometry",
    "ColorGeometry",
    "Point",
    "Box",
    "Color",
}


def _truth(value: str | None, default: bool, el, path) -> bool:
    if value is None:
        return default
    v = value.strip().lower()
    if v in ("true", "1"):
        return True
    if v in ("false", "0"):
        return False
    raise ModelError(f"expected true or false, got '{value}'", file=path, line=el.sourceline, element=local_name(el))


class _FlatReader:
    """Reads one flat module; every error names file, line, element and component."""

    def __init__(self, path: str):
        self.path = path
        self.events: dict[str, Event] = {}
        self.lines: dict[str, int] = {}

    def err(self, reason, el=None, automaton=None, cls=ModelError):
        return cls(
            reason,
            file=self.path,
            line=None if el is None else el.sourceline,
            element=None if el is None else local_name(el),
            automaton=automaton,
        )

    def unsupported(self, el, automaton=None):
        name = local_name(el)
        what = "extended finite automata" if name in ("VariableComponent", "GuardActionBlock") else "parameterised"
        return self.err(f"{what} construct <{name}> is not supported by this reader", el, automaton, UnsupportedError)

    def children(self, el, automaton=None):
        """Element children, geometry and comments skipped, parameterised constructs refused."""
        for ch in el:
            if not isinstance(ch.tag, str):
                continue
            name = local_name(ch)
            if name in _GEOMETRY:
                continue
            if name in _PARAMETERISED:
                raise self.unsupported(ch, automaton)
            yield name, ch

    def read(self, tree) -> Model:
        root = tree.getroot()
        if local_name(root) != "Module":
            raise self.err(f"root element is <{local_name(root)}>, expected <Module>", root)
        ns = root.tag[1:].split("}")[0] if root.tag.startswith("{") else ""
        if ns != NS:
            raise self.err(f"namespace '{ns}' is not the Waters module namespace {NS}", root)
        name = root.get("Name") or Path(self.path).stem
        comment = ""
        components = []
        for tag, el in self.children(root):
            if tag == "Comment":
                comment = (el.text or "").strip()
            elif tag == "EventDeclList":
                self.read_events(el)
            elif tag == "ComponentList":
                for ctag, cel in self.children(el):
                    if ctag != "SimpleComponent":
                        raise self.err(f"unexpected element <{ctag}> in <ComponentList>", cel)
                    components.append(self.read_component(cel))
            else:
                raise self.err(f"unexpected element <{tag}> in <Module>", el)
        seen = {}
        for a in components:
            if a.name in seen:
                raise self.err(
                    f"duplicate component name '{a.name}' (first at line {seen[a.name]})", None, a.name
                ).located(line=self.lines.get(a.name))
            seen[a.name] = self.lines.get(a.name)
        return Model(name, dict(self.events), tuple(components), source=self.path, comment=comment, lines=self.lines)

    def read_events(self, el):
        for tag, ev in self.children(el):
            if tag != "EventDecl":
                raise self.err(f"unexpected element <{tag}> in <EventDeclList>", ev)
            name = ev.get("Name")
            if not name:
                raise self.err("event declaration without a Name", ev)
            kind_s = ev.get("Kind")
            if kind_s not in _EVENT_KINDS:
                raise self.err(f"event '{name}': unknown Kind '{kind_s}'", ev)
            for sub_tag, sub in self.children(ev):
                if sub_tag not in ("Comment", "AttributeMap", "ColorGeometry"):
                    raise self.err(f"unexpected element <{sub_tag}> in event declaration '{name}'", sub)
            if name in self.events:
                raise self.err(f"event '{name}' declared twice", ev)
            self.events[name] = Event(name, _EVENT_KINDS[kind_s], _truth(ev.get("Observable"), True, ev, self.path))

    def identifier(self, el, automaton):
        tag = local_name(el)
        if tag in _PARAMETERISED:
            raise self.unsupported(el, automaton)
        if tag != "SimpleIdentifier":
            raise self.err(f"unexpected element <{tag}> in a label", el, automaton)
        name = el.get("Name")
        if name is None:
            raise self.err("identifier without a Name", el, automaton)
        ev = self.events.get(name)
        if ev is None:
            raise self.err(f"event '{name}' is not declared in <EventDeclList>", el, automaton)
        return ev

    def labels(self, block, automaton):
        out = []
        for tag, el in self.children(block, automaton):
            out.append(self.identifier(el, automaton))
        return out

    def read_component(self, el) -> Automaton:
        name = el.get("Name")
        if not name:
            raise self.err("component without a Name", el)
        self.lines[name] = el.sourceline
        kind_s = el.get("Kind")
        if kind_s not in _COMPONENT_KINDS:
            raise self.err(f"unknown component Kind '{kind_s}'", el, name)
        graph = None
        for tag, ch in self.children(el, name):
            if tag == "Graph":
                if graph is not None:
                    raise self.err("two <Graph> elements", ch, name)
                graph = ch
            elif tag in ("Comment", "AttributeMap"):
                continue
            else:
                raise self.err(f"unexpected element <{tag}> in component", ch, name)
        if graph is None:
            raise self.err("component without a <Graph>", el, name)
        blocked: list[Event] = []
        nodes: list[tuple[str, bool, list[Event], object]] = []
        edges: list[tuple[str, str, list[Event], object]] = []
        for tag, ch in self.children(graph, name):
            if tag == "LabelBlock":
                blocked += self.labels(ch, name)
            elif tag == "NodeList":
                for ntag, node in self.children(ch, name):
                    if ntag != "SimpleNode":
                        raise self.err(f"unexpected element <{ntag}> in <NodeList>", node, name)
                    nname = node.get("Name")
                    if nname is None:
                        raise self.err("node without a Name", node, name)
                    props = []
                    for sub_tag, sub in self.children(node, name):
                        if sub_tag == "EventList":
                            props += self.labels(sub, name)
                        elif sub_tag not in ("AttributeMap", "Comment"):
                            raise self.err(f"unexpected element <{sub_tag}> in node '{nname}'", sub, name)
                    for p in props:
                        if not p.is_proposition:
                            raise self.err(f"node '{nname}' is labelled with event '{p.name}', which is not a proposition", node, name)
                    nodes.append((nname, _truth(node.get("Initial"), False, node, self.path), props, node))
            elif tag == "EdgeList":
                for etag, edge in self.children(ch, name):
                    if etag != "Edge":
                        raise self.err(f"unexpected element <{etag}> in <EdgeList>", edge, name)
                    src, dst = edge.get("Source"), edge.get("Target")
                    if src is None or dst is None:
                        raise self.err("edge without Source or Target", edge, name)
                    evs = []
                    for sub_tag, sub in self.children(edge, name):
                        if sub_tag == "LabelBlock":
                            evs += self.labels(sub, name)
                        else:
                            raise self.err(f"unexpected element <{sub_tag}> in edge {src} -> {dst}", sub, name)
                    if not evs:
                        raise self.err(f"edge {src} -> {dst} has no event", edge, name)
                    for e in evs:
                        if e.is_proposition:
                            raise self.err(f"edge {src} -> {dst} is labelled with proposition '{e.name}'", edge, name)
                    edges.append((src, dst, evs, edge))
            else:
                raise self.err(f"unexpected element <{tag}> in <Graph>", ch, name)
        return self.build(name, _COMPONENT_KINDS[kind_s], el, blocked, nodes, edges)

    def build(self, name, kind, el, blocked, nodes, edges) -> Automaton:
        if not nodes:
            raise self.err("component has no states", el, name)
        index: dict[str, int] = {}
        for nname, _, _, node in nodes:
            if nname in index:
                raise self.err(f"duplicate state name '{nname}'", node, name)
            index[nname] = len(index)
        initials = [n for n in nodes if n[1]]
        if len(initials) != 1:
            which = ", ".join(f"'{n[0]}'" for n in initials)
            reason = "no initial state" if not initials else f"{len(initials)} initial states ({which}); exactly one is required"
            raise self.err(reason, el, name)
        alphabet: dict[str, Event] = {}
        props_in_alphabet: dict[str, Event] = {}
        for e in blocked:
            (props_in_alphabet if e.is_proposition else alphabet)[e.name] = e
        for _, _, evs, _ in edges:
            for e in evs:
                alphabet.setdefault(e.name, e)
        for _, _, props, _ in nodes:
            for p in props:
                props_in_alphabet.setdefault(p.name, p)
        # Alphabet in declaration order: deterministic and matches the file.
        order = {n: i for i, n in enumerate(self.events)}
        events = sorted(alphabet.values(), key=lambda e: order[e.name])
        eidx = {e.name: i for i, e in enumerate(events)}
        import numpy as np

        delta = np.full((len(nodes), len(events)), -1, dtype=np.int32)
        for src, dst, evs, edge in edges:
            for s in (src, dst):
                if s not in index:
                    raise self.err(f"edge {src} -> {dst}: unknown state '{s}'", edge, name)
            si, ti = index[src], index[dst]
            for e in evs:
                cur = delta[si, eidx[e.name]]
                if cur >= 0 and cur != ti:
                    raise self.err(
                        f"nondeterministic: state '{src}' has two '{e.name}' transitions "
                        f"(to '{nodes[cur][0]}' and '{dst}'); nondeterministic automata are not supported",
                        edge,
                        name,
                    )
                delta[si, eidx[e.name]] = ti
        props: dict[str, np.ndarray] = {}
        for p in props_in_alphabet:
            props[p] = np.array([any(q.name == p for q in n[2]) for n in nodes], dtype=bool)
        marked = props.pop(MARKING, np.ones(len(nodes), dtype=bool))
        return Automaton(
            name, kind, tuple(events), tuple(n[0] for n in nodes), index[initials[0][0]], delta, marked, props
        )


def read_wmod(path: str | Path, data: bytes | None = None) -> Model:
    """Read a Waters module file.

    Parameters
    ----------
    path : str or Path
        The file (or, with ``data``, the name used in messages).
    data : bytes, optional
        The file's content, if already in memory.

    Returns
    -------
    Model

    Raises
    ------
    ModelError
        Malformed XML, a DTD, an unknown state or event, duplicate names, zero
        or several initial states, nondeterminism, ...  The message names the
        file, the line, the element and the component.
    UnsupportedError
        A construct this reader does not compile (parameterised modules, EFA).
    """
    path = str(path)
    tree = parse_xml(path, data)
    return _FlatReader(path).read(tree)


# -- writer ------------------------------------------------------------------------


def _E(tag, **attrs):
    el = etree.Element(f"{{{NS}}}{tag}")
    for k, v in attrs.items():
        el.set(k, v)
    return el


def _sub(parent, tag, **attrs):
    el = etree.SubElement(parent, f"{{{NS}}}{tag}")
    for k, v in attrs.items():
        el.set(k, v)
    return el


def _write_component(a: Automaton, parent) -> None:
    comp = _sub(parent, "SimpleComponent", Kind=_KIND_NAMES[a.kind], Name=a.name)
    graph = _sub(comp, "Graph")
    used = set()
    for _, e, _ in a.transitions():
        used.add(e)
    blocked = [a.events[j].name for j in range(a.n_events) if j not in used]
    write_marking = not bool(a.marked.all())
    props = dict(a.propositions)
    if write_marking:
        props = {MARKING: a.marked, **props}
    blocked += [p for p, v in props.items() if not v.any()]
    if blocked:
        lb = _sub(graph, "LabelBlock")
        for n in blocked:
            _sub(lb, "SimpleIdentifier", Name=n)
    nl = _sub(graph, "NodeList")
    n = a.n_states
    radius = max(80.0, 40.0 * n / math.pi)
    for i in range(n):
        attrs = {"Name": a.states[i]}
        if i == a.initial:
            attrs["Initial"] = "true"
        node = _sub(nl, "SimpleNode", **attrs)
        here = [p for p, v in props.items() if v[i]]
        if here:
            elist = _sub(node, "EventList")
            for p in here:
                _sub(elist, "SimpleIdentifier", Name=p)
        ang = 2 * math.pi * i / max(n, 1)
        pg = _sub(node, "PointGeometry")
        _sub(pg, "Point", X=str(int(radius + 40 + radius * math.cos(ang))), Y=str(int(radius + 40 + radius * math.sin(ang))))
    grouped: dict[tuple[int, int], list[str]] = defaultdict(list)
    for s, e, t in a.transitions():
        grouped[(s, t)].append(a.events[e].name)
    if grouped:
        el = _sub(graph, "EdgeList")
        for (s, t), evs in sorted(grouped.items()):
            edge = _sub(el, "Edge", Source=a.states[s], Target=a.states[t])
            lb = _sub(edge, "LabelBlock")
            for name in evs:
                _sub(lb, "SimpleIdentifier", Name=name)


def wmod_bytes(model: Model) -> bytes:
    """Serialise ``model`` as a Waters module (UTF-8 bytes)."""
    root = etree.Element(f"{{{NS}}}Module", nsmap={None: NS, "ns2": NS_BASE})
    root.set("Name", model.name)
    if model.comment:
        c = etree.SubElement(root, f"{{{NS_BASE}}}Comment")
        c.text = model.comment
    decls = _sub(root, "EventDeclList")
    events = dict(model.events)
    for a in model.components:
        for e in a.events:
            events.setdefault(e.name, e)
        for p in a.propositions:
            events.setdefault(p, Event(p, EventKind.PROPOSITION))
    events.setdefault(MARKING, Event(MARKING, EventKind.PROPOSITION))
    for e in events.values():
        attrs = {"Kind": _EVENT_KIND_NAMES[e.kind], "Name": e.name}
        if not e.observable:
            attrs["Observable"] = "false"
        _sub(decls, "EventDecl", **attrs)
    comps = _sub(root, "ComponentList")
    for a in model.components:
        _write_component(a, comps)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", standalone=True, pretty_print=True)


def write_wmod(model: Model, path: str | Path) -> None:
    """Write ``model`` to ``path`` as a Waters module."""
    Path(path).write_bytes(wmod_bytes(model))
