"""Tiny models for the report, diff, certify and draw tests: two machines and a one-place buffer.

M1 and M2 start (s1, s2: controllable) and finish (f1, f2: uncontrollable);
B is a buffer of one place between them (f1 fills it, s2 empties it).  With
B the closed loop is *not* controllable (M1 may finish into a full buffer:
``s1 f1 s1`` then f1 is disabled by B in state 1), so the model gives
failing checks with short counterexamples; without B the closed loop has more
strings (``s1 f1 s1 f1``), which the diff tests look for.
"""

from pathlib import Path

from verifier.model.automaton import Automaton, ComponentKind, Event, EventKind
from verifier.model.model import Model
from verifier.formats.wmod import write_wmod

U = EventKind.UNCONTROLLABLE
S1, F1, S2, F2 = Event("s1"), Event("f1", U), Event("s2"), Event("f2", U)


def machine(i: int, marked=("I",)) -> Automaton:
    s, f = (S1, F1) if i == 1 else (S2, F2)
    return Automaton.from_transitions(
        f"M{i}", ComponentKind.PLANT, [s, f], ["I", "W"], "I", [("I", s.name, "W"), ("W", f.name, "I")], marked=list(marked)
    )


def buffer(marked=("0", "1")) -> Automaton:
    return Automaton.from_transitions("B", ComponentKind.SPEC, [F1, S2], ["0", "1"], "0", [("0", "f1", "1"), ("1", "s2", "0")], marked=list(marked))


def model(with_buffer: bool = True, *, buffer_marked=("0", "1"), extra=()) -> Model:
    comps = [machine(1), machine(2)] + ([buffer(buffer_marked)] if with_buffer else []) + list(extra)
    return Model.from_components("small", comps)


PROPS = """model = "{model}"

[[check]]
name = "nonblocking"
kind = "nonblocking"
description = "the closed loop can always come back to idle"

[[check]]
name = "controllable"
kind = "controllable"

[[check]]
name = "not-both-working"
kind = "invariant"
predicate = "not (M1 == W and M2 == W)"
"""


def write_case(tmp: Path, *, with_buffer: bool = True, name: str = "small.wmod") -> tuple[Path, Path]:
    """Write the model and a property file with three checks; returns (model, properties)."""
    (tmp / "models").mkdir(parents=True, exist_ok=True)
    (tmp / "props").mkdir(parents=True, exist_ok=True)
    mp = tmp / "models" / name
    write_wmod(model(with_buffer), mp)
    pp = tmp / "props" / "small.toml"
    pp.write_text(PROPS.format(model=f"../models/{name}"))
    return mp, pp


def chain(n: int, marked: str) -> Automaton:
    """A line 0 -a-> 1 -a-> ... -a-> n-1, a self-loop b everywhere; ``marked``: 'first' or 'last'
    (the livelock searches' hand examples: tests/model/test_meet.py, test_closure.py, tests/bdd/test_settle.py)."""
    a, b = Event("a"), Event("b")
    states = [str(i) for i in range(n)]
    trans = [(str(i), "a", str(i + 1)) for i in range(n - 1)] + [(s, "b", s) for s in states]
    return Automaton.from_transitions("L", ComponentKind.PLANT, [a, b], states, "0", trans,
                                      marked=[states[0] if marked == "first" else states[-1]])
