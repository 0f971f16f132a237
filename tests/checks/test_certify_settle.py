"""The certificate audit judges a recorded livelock as a check run does.

A livelock of the blocking transfer line grown to ``N = 10`` (about 10^10 states) is too
big for the reference checker's budget: the audit compiles the certified copy with the
check's module parameters, replays the trace and settles the claim by a search other
than the engine that made it (:func:`verifier.checks.runners.confirm_claim`).  A tampered
claim is rejected; a claim no independent search settles in time is ``undecided``, never
``ok``.
"""

import json
import shutil

import pytest
from click.testing import CliRunner

from verifier.checks.certify import audit
from verifier.cli import main

from conftest import ROOT

TLINE = ROOT / "models" / "waters" / "transfer_line" / "tline_1_block.wmod"
TLINE_OK = ROOT / "models" / "waters" / "transfer_line" / "tline_1.wmod"

PROPS = """[[check]]
name = "tl"
kind = "nonblocking"
model = "tline_1_block.wmod"
engine = "compositional"
params = { N = 10 }

[[check]]
name = "ok"
kind = "nonblocking"
model = "tline_1.wmod"
engine = "compositional"
params = { N = 10 }
"""


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    """A certificate of the compositional engine's livelock on tline_1_block, N = 10."""
    d = tmp_path_factory.mktemp("settle")
    shutil.copy(TLINE, d / TLINE.name)
    shutil.copy(TLINE_OK, d / TLINE_OK.name)
    (d / "p.toml").write_text(PROPS)
    cert = d / "cert" / "certificate.json"
    r = run("certify", d / "p.toml", "--baseline", cert, "--write", "--quiet")
    assert r.exit_code == 0, r.output  # a first baseline: the blocking line fails, the other passes
    c = json.loads(cert.read_text())["checks"][0]
    assert c["verdict"] == "fail" and c["counterexample"]["kind"] == "livelock" and c["engine"] == "compositional"
    return cert


def _edited(cert, tmp_path, edit, check=0):
    """A copy of the baseline folder with ``edit`` applied to a check record."""
    dst = tmp_path / "copy"
    shutil.copytree(cert.parent.parent, dst)
    path = dst / cert.parent.name / cert.name
    doc = json.loads(path.read_text())
    edit(doc["checks"][check])
    path.write_text(json.dumps(doc))
    return path


def _item(a):
    return next(i for i in a.items if i.name == "counterexample tl")


def test_a_big_livelock_is_settled_by_another_search(baseline):
    a = audit(baseline)
    i = _item(a)
    assert a.valid and not a.undecided and i.status == "ok", a.to_json()
    assert "BDD search" in i.message


def _walk(model, n, seed):
    """A seeded random walk of ``n`` events in the product of ``model``'s components, as a livelock claim."""
    import random

    from verifier.result import Counterexample, Step, Trace

    comps = list(model.components)
    events = sorted({e.name for a in comps for e in a.events})

    def step(s, ev):
        if any(a.has_event(ev) and a.step(q, ev) is None for a, q in zip(comps, s)):
            return None
        return [a.step(q, ev) if a.has_event(ev) else q for a, q in zip(comps, s)]

    rng = random.Random(seed)
    s, steps = [a.initial for a in comps], []
    for _ in range(n):
        s = step(s, ev := rng.choice([e for e in events if step(s, e) is not None]))
        steps.append(Step(ev, tuple(a.states[q] for a, q in zip(comps, s))))
    trace = Trace(tuple(a.name for a in comps), tuple(a.states[a.initial] for a in comps), tuple(steps))
    return Counterexample("livelock", trace, message="forged")


def test_a_forged_livelock_beyond_the_budget_is_rejected(baseline, tmp_path, monkeypatch):
    """A claimed livelock on the nonblocking line: the trace replays, the reference checker's budget
    (made tiny here, as it is for 10^20 states) does not reach a marked state, the BDD search does."""
    from verifier.checks import runners
    from verifier.formats.wmod import read_wmod

    monkeypatch.setattr(runners, "REPLAY_STATES", 2)
    monkeypatch.setattr(runners, "REPLAY_STATES_MIN", 2)
    cex = _walk(read_wmod(TLINE_OK, params={"N": 10}), 40, seed=3)

    def forge(c):
        c["verdict"], c["counterexample"] = "fail", cex.to_json()

    a = audit(_edited(baseline, tmp_path, forge, check=1))
    i = next(i for i in a.items if i.name == "counterexample ok")
    assert a.failed and not a.valid and i.status == "failed", a.to_json()
    assert "a marked state is reachable" in i.message and "BDD search" in i.message


def test_a_claim_of_the_bdd_engine_is_not_settled_by_it(baseline, tmp_path, monkeypatch):
    """Recorded as the BDD engine's claim, the BDD fixpoints may not settle it: the explicit
    meet-in-the-middle search does; with it and the explicit engine's search bounded away
    (10^10 states), the audit is undecided (exit 3), not valid."""
    from verifier.checks import runners

    def as_bdd(c):
        c["engine"] = "bdd"

    path = _edited(baseline, tmp_path, as_bdd)
    i = _item(audit(path))
    assert i.status == "ok" and "meet-in-the-middle" in i.message and "BDD search" not in i.message, i.message
    monkeypatch.setattr(runners, "MEET_STATES", 1)
    monkeypatch.setattr(runners, "SETTLE_STATES", 1)
    a = audit(path)
    i = _item(a)
    assert not a.valid and not a.failed and a.undecided and i.status == "undecided", a.to_json()
    assert "claimed by the bdd engine" in i.message and "BDD search" not in i.message
    r = run("certificate", "audit", path)
    assert r.exit_code == 3 and "UNDECIDED" in r.output


def test_the_check_parameters_compile_the_copy(baseline, tmp_path):
    """Without its parameters the copy is the N = 3 line, whose components the trace does not all name."""
    def no_params(c):
        c["spec"]["options"].pop("params")

    i = _item(audit(_edited(baseline, tmp_path, no_params)))
    assert i.status == "skipped"
