"""``verifier synth``: every engine and output kind, the output read back and its closed loop checked.

The file written is read again (:func:`verifier.formats.io.read_model`) and
the closed loop of its supervisor(s) with the plants compared with the
explicit supC's by :mod:`reference` (a naive product and language
comparison sharing no code with the engines): languages and marked
languages must be equal.  Disabling conditions are checked state by state
against the explicit supC's transitions in :mod:`test_bdd_synthesis`; here,
that the file holds them.
"""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner
from conftest import WATERS

import reference as ref
from verifier.cli import main
from verifier.explicit.synthesis import supcon
from verifier.formats.io import load_model, read_model
from verifier.model.automaton import ComponentKind

MODELS = [WATERS / "simple/small_factory_2.wmod", WATERS / "simple/bfactory.wmod", WATERS / "batch_tank/cjn5.wmod"]


def _run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def _closed_loop(plants, sups):
    return ref.sync_product([ref.from_automaton(g) for g in plants] + [ref.from_automaton(s) for s in sups])


def _supc_loop(path):
    m = load_model(path)
    r = supcon(m.plants, m.specifications)
    return m, _closed_loop(m.plants, [r.supervisor]), r


@pytest.mark.parametrize("engine", ["explicit", "bdd"])
@pytest.mark.parametrize("kind", ["full", "reduced"])
@pytest.mark.parametrize("model", MODELS, ids=lambda p: p.stem)
def test_the_written_supervisor_reads_back_with_the_closed_loop_of_the_supc(tmp_path, engine, kind, model):
    if engine == "bdd":
        pytest.importorskip("dd.cudd")
    out = tmp_path / "sup.wmod"
    r = _run("synth", model, "-o", out, "--engine", engine, "--output-kind", kind, "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["engine"] == engine and doc["output_kind"] == kind
    m, want, res = _supc_loop(model)
    assert doc["supervisor"] == [res.states, res.transitions]
    back = read_model(out)
    sup = back["supC"]
    assert sup.kind is ComponentKind.SUPERVISOR
    plants = [c for c in back.components if c.kind is ComponentKind.PLANT]
    assert sorted(p.name for p in plants) == sorted(p.name for p in m.plants)
    holds, _ = ref.equivalence(_closed_loop(plants, [sup]), want)
    assert holds
    if kind == "reduced":
        red = doc["reduction"]
        assert red["verified"] == "pass" and red["states_before"] == res.states
        assert sup.n_states == red["states_after"] <= res.states


def test_reduce_to_a_one_automaton_format_writes_the_reduced_supervisor_alone(tmp_path):
    out = tmp_path / "sup.fsm"
    r = _run("synth", MODELS[1], "-o", out, "--reduce")
    assert r.exit_code == 0, r.output
    assert "verified" in r.output and "supervisor alone" in r.output
    back = read_model(out)
    (sup,) = back.components
    m, want, _ = _supc_loop(MODELS[1])
    sup = sup.replace(kind=ComponentKind.SUPERVISOR)
    holds, _ = ref.equivalence(_closed_loop(m.plants, [sup]), want)
    assert holds


def test_local_supervisors_read_back_and_their_joint_closed_loop_is_the_supcs(tmp_path):
    out = tmp_path / "local.wmod"
    r = _run("synth", MODELS[0], "-o", out, "--output-kind", "local", "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["nonconflicting"] is True and len(doc["local"]) == 2
    back = read_model(out)
    sups = [c for c in back.components if c.kind is ComponentKind.SUPERVISOR]
    plants = [c for c in back.components if c.kind is ComponentKind.PLANT]
    assert len(sups) == 2
    _, want, _ = _supc_loop(MODELS[0])
    holds, _ = ref.equivalence(_closed_loop(plants, sups), want)
    assert holds


@pytest.mark.parametrize("ext", [".json", ".txt"])
def test_disabling_conditions_are_written(tmp_path, ext):
    pytest.importorskip("dd.cudd")
    out = tmp_path / f"cond{ext}"
    r = _run("synth", MODELS[0], "-o", out, "--output-kind", "conditions")
    assert r.exit_code == 0, r.output
    text = out.read_text()
    if ext == ".json":
        conds = {c["event"]: c for c in json.loads(text)["conditions"]}
        assert set(conds) == {"start1", "start2", "repair1"}
        assert conds["start1"]["predicate"] == "buffer == full"
    else:
        assert "start1: buffer == full" in text
    assert "guarded by the conditions = the supC's: verified" in r.output


def test_disabling_conditions_with_the_specifications_in_the_loop(tmp_path):
    """--care loop (CIF's care set): only what the specification automata do not disable themselves."""
    pytest.importorskip("dd.cudd")
    out = tmp_path / "cond.json"
    r = _run("synth", MODELS[0], "-o", out, "--output-kind", "conditions", "--care", "loop", "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["verified"] is True and doc["care"] == "loop"
    plants = json.loads(_run("synth", MODELS[0], "-o", tmp_path / "p.json", "--output-kind", "conditions",
                             "--json").output)
    assert doc["conditions"] <= plants["conditions"] and plants["verified"] is True
    assert json.loads(out.read_text())["care"] == "loop"


def test_synth_refusals_exit_2_before_any_work(tmp_path):
    r = _run("synth", MODELS[0], "-o", tmp_path / "c.wmod", "--output-kind", "conditions")
    assert r.exit_code == 2 and ".json or .txt" in r.output
    r = _run("synth", MODELS[0], "-o", tmp_path / "s.wmod", "--reduce", "--output-kind", "local")
    assert r.exit_code == 2
    r = _run("synth", MODELS[0], "-o", tmp_path / "s.fsm", "--output-kind", "local")
    assert r.exit_code == 2 and "one automaton" in r.output
    assert not list(tmp_path.iterdir())


def test_a_one_state_supc_is_reduced_to_one_state(tmp_path):
    out = tmp_path / "s.wmod"
    r = _run("synth", WATERS / "simple/bad_factory.wmod", "-o", out, "--reduce")
    assert r.exit_code == 0, r.output
    assert read_model(out)["supC"].n_states == 1
