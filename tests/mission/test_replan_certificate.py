"""Certificates of passes with the battery and the replanner (verifier.mission.replan_certificate).

The certificate lists the search's states in the reference simulator's state space; the checker steps every one
with EnergySimulator alone.  The real certificates validate; tampered ones (a state dropped, a battery level
changed, the initial state missing, a bad state added, another policy's hash) are rejected.  Default suite: fig6_3
with 6 units at resolution 1.0 and the battery monitor (105 states); slow: a two-phase mission whose replanner
drops a phase (replan choices with ranks), and certify + audit.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from verifier.checks.mission import run_mission_check
from verifier.checks.outcome import Context
from verifier.checks.proofs import validate_certificate
from verifier.formats.io import load_model
from verifier.formats.properties import CheckSpec
from verifier.mission.energy_replay import DEAD
from verifier.mission.generic_certificate import decode_array, encode_array

ROOT = Path(__file__).resolve().parents[2]
AUV = ROOT / "models" / "auv"
FIG63 = AUV / "missions" / "fig6_3.txt"
CONSUMPTION = AUV / "missions" / "consumption.toml"
OFF = "goal == none or (G_bat != On and G_cam != On and G_ctd != On and G_gps != On)"

TWO_PHASES = """Phase:1;
Start:0.0; 0.0;-1.0;0.0;0.0; 0.0; 0;0;0;0;
Task: 2.0; 0.0;-1.0;0.0;0.0; 0.0; 1;0;0;0; 180; navegacao; 0.5;

Phase:2;
Start:4.0; 0.0;-1.0;0.0;0.0; 0.0;
Task: 6.0; 0.0;-1.0;0.0;0.0; 0.0; 1;0;0;0; 120; navegacao; 0.8;

Launch: -1.0; 0.0; 0.0;0.0;0.0; 0.0;
Recovery: 3.0; 1.0; 0.0;0.0;0.0; 0.0;
"""


def _certify(folder, kind, *, mission=FIG63, battery="6", resolution="1.0", monitor="true", **extra):
    opts = {"policy": str(AUV / "manager.toml"), "mission": str(mission), "environment": "vehicle",
            "battery": battery, "resolution": resolution, "tolerance": "0.1", "monitor": monitor, "margin": "upper",
            "consumption": str(CONSUMPTION), **extra}
    spec = CheckSpec(kind, kind, (AUV / "auv.wmod").resolve(), opts)
    out = run_mission_check(spec, load_model(spec.model), Context(certificate_dir=Path(folder)))
    assert out.error is None and out.verdict == "pass", (out.error, out.verdict)
    assert out.result.proof is not None and out.result.proof.certificate
    return out, Path(out.result.proof.certificate)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The three certified kinds on fig6_3 with 6 units (the monitor sends the vehicle home in time)."""
    tmp = tmp_path_factory.mktemp("replan-cert")
    return {kind: _certify(tmp, kind, **({"predicate": OFF} if kind == "mission-invariant" else {}))
            for kind in ("energy-safe", "mission-invariant", "replan-feasible")}


def _checks(v):
    return {c.name: c for c in v.checks}


def _tampered(path: Path, tmp_path: Path, fn) -> Path:
    doc = json.loads(path.read_text())
    fn(doc)
    out = tmp_path / f"tampered-{path.name}"
    out.write_text(json.dumps(doc))
    return out


def _rows(doc):
    sec = doc["states"]
    return decode_array(sec["rows"], (sec["count"], len(sec["components"])), "rows").copy()


def _set_rows(doc, rows):
    doc["states"]["rows"] = encode_array(rows)
    doc["states"]["count"] = int(rows.shape[0])


def _initial_row(doc) -> int:
    """The row of the initial state: the one whose plan cursor is the first and whose battery is the full one."""
    sec = doc["states"]
    n = len(sec["components"]) - 5
    rows = _rows(doc)
    keys = sec["values"][n]
    top = rows[:, -2].max()
    for i, r in enumerate(rows.tolist()):
        st = json.loads(keys[r[n]])
        if st[2] == ["main", 0] and r[-2] == top and sec["values"][n + 2][r[n + 2]] == "launch":
            return i
    raise AssertionError("no initial row")


@pytest.mark.parametrize("kind", ["energy-safe", "mission-invariant", "replan-feasible"])
def test_the_real_certificate_validates(small, kind):
    out, path = small[kind]
    v = validate_certificate(path)
    assert v.valid, v.message
    c = _checks(v)
    assert {"model", "policy", "mission", "consumption", "environment", "states", "init", "consecution",
            "property"} <= set(c)
    doc = json.loads(path.read_text())
    assert doc["proof"]["kind"] == "states" and doc["property"]["kind"] == kind
    assert doc["states"]["count"] == out.result.states  # one simulator state per search state


def test_a_dropped_state_is_rejected(small, tmp_path):
    _out, path = small["energy-safe"]
    doc0 = json.loads(path.read_text())
    init = _initial_row(doc0)
    victim = next(i for i in range(doc0["states"]["count"]) if i != init)

    def drop(doc):
        rows = _rows(doc)
        _set_rows(doc, np.delete(rows, victim, axis=0))

    v = validate_certificate(_tampered(path, tmp_path, drop))
    assert not v.valid and not _checks(v)["consecution"].ok


def test_a_changed_battery_level_is_rejected(small, tmp_path):
    _out, path = small["energy-safe"]
    doc0 = json.loads(path.read_text())
    init = _initial_row(doc0)
    rows0 = _rows(doc0)
    victim = next(i for i in range(rows0.shape[0]) if i != init and rows0[i, -2] > 0)

    def lower(doc):
        rows = _rows(doc)
        rows[victim, -2] -= 1  # one level less: that state is no longer the one the simulator reaches
        _set_rows(doc, rows)

    v = validate_certificate(_tampered(path, tmp_path, lower))
    assert not v.valid
    c = _checks(v)
    assert not c["consecution"].ok or not c["states"].ok


def test_a_missing_initial_state_is_rejected(small, tmp_path):
    _out, path = small["mission-invariant"]
    init = _initial_row(json.loads(path.read_text()))

    def drop(doc):
        _set_rows(doc, np.delete(_rows(doc), init, axis=0))

    v = validate_certificate(_tampered(path, tmp_path, drop))
    assert not v.valid and not _checks(v)["init"].ok


def test_a_bad_state_listed_is_rejected(small, tmp_path):
    """An exhausted battery added to the energy-safe invariant (it has no successors: still inductive)."""
    _out, path = small["energy-safe"]

    def add(doc):
        rows = _rows(doc)
        extra = rows[-1].copy()
        extra[-2] = extra[-1] = DEAD
        if any((r == extra).all() for r in rows):
            extra[:-2] = rows[0, :-2]
        _set_rows(doc, np.vstack([rows, extra]))

    v = validate_certificate(_tampered(path, tmp_path, add))
    c = _checks(v)
    assert not v.valid and c["consecution"].ok and not c["property"].ok, v.message
    assert "exhausted" in c["property"].message


def test_a_wrong_policy_hash_is_rejected(small, tmp_path):
    _out, path = small["replan-feasible"]

    def other(doc):
        doc["joint"]["policy"]["sha256"] = "0" * 64

    v = validate_certificate(_tampered(path, tmp_path, other))
    assert not v.valid and not _checks(v)["policy"].ok


def test_ranks_over_more_events_than_the_nominal_ones_are_rejected(small, tmp_path):
    """replan-feasible's ranks use the manager's and the nominal events: a certificate that admits a fault is not
    one of the check's property."""
    _out, path = small["replan-feasible"]

    def more(doc):
        doc["joint"]["allowed"] = sorted(set(doc["joint"]["allowed"]) | {"er_mup"})

    v = validate_certificate(_tampered(path, tmp_path, more))
    assert not v.valid and not _checks(v)["property"].ok and "nominal" in _checks(v)["property"].message


def test_another_predicate_is_checked_not_assumed(small, tmp_path):
    """The invariant of a true predicate does not prove a false one."""
    _out, path = small["mission-invariant"]

    def other(doc):
        doc["property"]["predicate"] = "mode != normal"

    v = validate_certificate(_tampered(path, tmp_path, other))
    assert not v.valid and _checks(v)["consecution"].ok and not _checks(v)["property"].ok


def test_sat_stays_not_implemented():
    spec = CheckSpec("t", "no-stall", (AUV / "auv.wmod").resolve(),
                     {"policy": str(AUV / "manager.toml"), "mission": str(FIG63), "battery": "6",
                      "consumption": str(CONSUMPTION), "engine": "sat"})
    out = run_mission_check(spec, load_model(spec.model), Context())
    assert out.error and "not implemented" in out.error


@pytest.mark.slow
def test_replan_choices_are_certified_with_ranks(tmp_path):
    """A two-phase mission whose replanner drops phase 2 at some gauge readings: every plan chosen has a rank;
    a choice whose rank is removed, or a rank that does not fall, is rejected."""
    mission = tmp_path / "two.txt"
    mission.write_text(TWO_PHASES)
    out, path = _certify(tmp_path, "replan-feasible", mission=mission, battery="3", resolution="2.0",
                         monitor="false")
    assert out.result.details["replan_edges"] > 0
    v = validate_certificate(path)
    assert v.valid, v.message
    assert "choices" in _checks(v)["property"].message and "(0 choices)" not in _checks(v)["property"].message
    doc = json.loads(path.read_text())
    rank = decode_array(doc["states"]["rank"], (doc["states"]["count"],), "rank")

    def unranked(d):
        r = rank.copy()
        r[r > 0] = -1  # only the plans' ends keep a rank
        d["states"]["rank"] = encode_array(r)

    v = validate_certificate(_tampered(path, tmp_path, unranked))
    assert not v.valid and not _checks(v)["property"].ok

    def flat(d):
        r = rank.copy()
        r[r > 0] = 1  # no rank falls from 1 to 1
        d["states"]["rank"] = encode_array(r)

    v = validate_certificate(_tampered(path, tmp_path, flat))
    assert not v.valid and not _checks(v)["property"].ok


@pytest.mark.slow
def test_certify_writes_them_and_audit_validates_and_binds_them(tmp_path):
    from click.testing import CliRunner

    from verifier.checks.certify import audit
    from verifier.cli import main

    (tmp_path / "p.toml").write_text(f'''model = "{AUV / 'auv.wmod'}"
[defaults]
mission = "{FIG63}"
consumption = "{CONSUMPTION}"
policy = "{AUV / 'manager.toml'}"
environment = "vehicle"
battery = "6"
resolution = "1.0"
tolerance = "0.1"
margin = "upper"
monitor = "true"

[[check]]
name = "safe"
kind = "energy-safe"

[[check]]
name = "off"
kind = "mission-invariant"
predicate = "{OFF}"
''')
    cert = tmp_path / "base" / "certificate.json"
    r = CliRunner().invoke(main, ["certify", str(tmp_path / "p.toml"), "--baseline", str(cert), "--write", "--quiet"],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    items = {i.name: i for i in audit(cert).items}
    assert items["proof safe"].status == "ok" and items["proof off"].status == "ok", items
    # the two proofs swapped: each is valid, neither proves the other check's property
    doc = json.loads(cert.read_text())
    by = {c["name"]: c for c in doc["checks"]}
    by["safe"]["proof"], by["off"]["proof"] = by["off"]["proof"], by["safe"]["proof"]
    cert.write_text(json.dumps(doc))
    items = {i.name: i for i in audit(cert).items}
    assert items["proof safe"].status == "failed" and items["proof off"].status == "failed"


# ---------------------------------------------------------------- the liveness kinds and no-stall with a battery

@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """Passes of the liveness kinds and no-stall with a battery.

    fig6_3 with 6 units and the monitor (105 states): mission-nonblocking (any events) and no-stall; the two-phase
    mission with 3 units at resolution 1.0 without the monitor: nominal-completion from the initial state (44 of
    its 51,548 states), whose replanner drops phase 2 at some gauge readings (plans 1,2 and 1 in the invariant).
    """
    tmp = tmp_path_factory.mktemp("replan-live")
    two = tmp / "two.txt"
    two.write_text(TWO_PHASES)
    return {
        "mission-nonblocking": _certify(tmp, "mission-nonblocking", via="any"),
        "no-stall": _certify(tmp, "no-stall"),
        "nominal-completion": _certify(tmp, "nominal-completion", mission=two, battery="3", resolution="1.0",
                                       monitor="false"),
    }


def _section(path, key):
    doc = json.loads(path.read_text())
    return decode_array(doc["states"][key], (doc["states"]["count"],), key)


@pytest.mark.parametrize("kind", ["mission-nonblocking", "no-stall", "nominal-completion"])
def test_the_real_liveness_certificate_validates(live, kind):
    out, path = live[kind]
    v = validate_certificate(path)
    assert v.valid, v.message
    c = _checks(v)
    assert {"policy", "mission", "consumption", "environment", "states", "init", "consecution", "property"} <= set(c)
    doc = json.loads(path.read_text())
    assert doc["property"]["kind"] == kind and doc["states"]["count"] == out.result.states
    if kind != "no-stall":
        assert doc["property"]["predicate"] == "goal != none"
        assert (_section(path, "rank") >= 0).all()
    if kind == "nominal-completion":
        assert doc["joint"]["from"] == "initial" and doc["joint"]["assume"] == ["in_h2o", "out_h2o", "end_*",
                                                                                "dt_col", "ok_col"]
        assert "no cycle" in c["property"].message
        n = len(doc["states"]["components"]) - 5
        assert sorted(doc["states"]["values"][n + 1]) == ["1", "1,2"]  # the replanner's choice is in the invariant
        assert out.result.states < out.result.details["joint_states"]  # the region from the initial state only


@pytest.mark.parametrize("kind", ["mission-nonblocking", "nominal-completion"])
def test_a_removed_or_flat_rank_is_rejected(live, tmp_path, kind):
    _out, path = live[kind]
    rank = _section(path, "rank")

    def removed(d):
        r = rank.copy()
        r[int(np.argmax(r))] = -1
        d["states"]["rank"] = encode_array(r)

    def flat(d):
        r = rank.copy()
        r[r > 0] = 1
        d["states"]["rank"] = encode_array(r)

    def zero(d):  # every state a goal by its rank
        d["states"]["rank"] = encode_array(np.zeros_like(rank))

    for fn in (removed, flat, zero):
        v = validate_certificate(_tampered(path, tmp_path, fn))
        assert not v.valid and _checks(v)["consecution"].ok and not _checks(v)["property"].ok, (fn.__name__, v.message)


def test_a_flat_order_is_rejected(live, tmp_path):
    """nominal-completion: an order that does not fall along the manager's edges proves no absence of cycles."""
    _out, path = live["nominal-completion"]
    order = _section(path, "order")

    def flat(d):
        d["states"]["order"] = encode_array(np.where(order >= 0, 0, order))

    v = validate_certificate(_tampered(path, tmp_path, flat))
    assert not v.valid and not _checks(v)["property"].ok and "manager" in _checks(v)["property"].message

    def missing(d):
        o = order.copy()
        o[int(np.argmax(o))] = -1
        d["states"]["order"] = encode_array(o)

    v = validate_certificate(_tampered(path, tmp_path, missing))
    assert not v.valid and not _checks(v)["property"].ok


@pytest.mark.parametrize("kind", ["mission-nonblocking", "no-stall", "nominal-completion"])
def test_a_dropped_state_or_a_changed_battery_is_rejected(live, tmp_path, kind):
    _out, path = live[kind]
    doc0 = json.loads(path.read_text())
    init = _initial_row(doc0)
    rows0 = _rows(doc0)
    victim = next(i for i in range(rows0.shape[0]) if i != init and rows0[i, -2] > 0)

    def drop(doc):
        rank, order = doc["states"].get("rank"), doc["states"].get("order")
        _set_rows(doc, np.delete(_rows(doc), victim, axis=0))
        for key, a in (("rank", rank), ("order", order)):
            if a is not None:
                doc["states"][key] = encode_array(np.delete(decode_array(a, (rows0.shape[0],), key), victim))

    def lower(doc):
        rows = _rows(doc)
        rows[victim, -2] -= 1
        _set_rows(doc, rows)

    for fn in (drop, lower):
        v = validate_certificate(_tampered(path, tmp_path, fn))
        c = _checks(v)
        assert not v.valid and (not c["consecution"].ok or not c["states"].ok), (fn.__name__, v.message)


def test_wrong_hashes_are_rejected(live, tmp_path):
    _out, path = live["nominal-completion"]
    for key in ("consumption", "mission"):
        v = validate_certificate(_tampered(path, tmp_path, lambda d, k=key: d["joint"][k].update(sha256="0" * 64)))
        assert not v.valid and not _checks(v)[key].ok


@pytest.mark.slow
def test_a_stall_is_found_by_the_checker():
    """A certificate written for a failing no-stall check (the thesis policy stalls with 9 units) is rejected by
    the property obligation: the checker finds the stall itself."""
    from verifier.checks.mission_replan import battery_simulator, replan_system
    from verifier.mission.replan_certificate import replan_certificate, validate_replan
    from verifier.mission.setup import DEFAULT_NOMINAL
    from verifier.sat.certificate import write_certificate

    opts = {"policy": str(AUV / "manager-thesis.toml"), "mission": str(FIG63), "environment": "vehicle",
            "battery": "9", "resolution": "1.0", "tolerance": "0.1", "monitor": "true", "margin": "upper",
            "consumption": str(CONSUMPTION)}
    spec = CheckSpec("stall", "no-stall", (AUV / "auv.wmod").resolve(), opts)
    out = run_mission_check(spec, load_model(spec.model), Context())
    assert out.verdict == "fail"
    setup, system, g, _ = replan_system(spec, load_model(spec.model), Context())
    cert = replan_certificate(spec, setup, system, g, battery_simulator(setup, system, DEFAULT_NOMINAL),
                              nominal=DEFAULT_NOMINAL, joint_extra={"via": "any", "wait_for": []})
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        v = validate_replan(write_certificate(Path(tmp) / "stall.cert.json", cert))
        c = _checks(v)
        assert not v.valid and c["consecution"].ok and not c["property"].ok and "stall" in c["property"].message
        # waiting for every automaton, the same states do not stall (the checker reads wait_for)
        cert["joint"]["wait_for"] = ["*"]
        assert validate_replan(write_certificate(Path(tmp) / "wait.cert.json", cert)).valid


def test_the_producer_refuses_ranks_where_no_goal_is_reachable():
    """mission-nonblocking with the nominal events fails on fig6_3 with 6 units: no certificate can be written."""
    from verifier.checks.mission_replan import battery_simulator, replan_system
    from verifier.errors import MissionError
    from verifier.mission.replan_certificate import replan_certificate
    from verifier.mission.setup import DEFAULT_NOMINAL, allowed_events

    opts = {"policy": str(AUV / "manager.toml"), "mission": str(FIG63), "environment": "vehicle",
            "battery": "6", "resolution": "1.0", "tolerance": "0.1", "monitor": "true", "margin": "upper",
            "consumption": str(CONSUMPTION)}
    spec = CheckSpec("nb", "mission-nonblocking", (AUV / "auv.wmod").resolve(), opts)
    setup, system, g, _ = replan_system(spec, load_model(spec.model), Context())
    allowed, _ = allowed_events(spec, setup, "nominal", DEFAULT_NOMINAL)
    with pytest.raises(MissionError, match="reach no goal"):
        replan_certificate(spec, setup, system, g, battery_simulator(setup, system, DEFAULT_NOMINAL),
                           nominal=DEFAULT_NOMINAL, predicate="goal != none",
                           live={"goal": g.is_goal, "allowed": allowed}, joint_extra={"via": "nominal"})


@pytest.mark.slow
def test_audit_validates_the_liveness_proofs_and_flags_a_battery_pass_without_one(tmp_path):
    """certify writes the proofs of mission-nonblocking, nominal-completion and no-stall passes with a battery; the
    audit binds and validates them, and reports a pass of a certified battery kind whose proof is gone."""
    from click.testing import CliRunner

    from verifier.checks.certify import audit
    from verifier.cli import main

    (tmp_path / "p.toml").write_text(f'''model = "{AUV / 'auv.wmod'}"
[defaults]
mission = "{FIG63}"
consumption = "{CONSUMPTION}"
policy = "{AUV / 'manager.toml'}"
environment = "vehicle"
battery = "6"
resolution = "1.0"
tolerance = "0.1"
margin = "upper"
monitor = "true"

[[check]]
name = "recoverable"
kind = "mission-nonblocking"
via = "any"

[[check]]
name = "stall"
kind = "no-stall"

[[check]]
name = "stall-nominal"
kind = "no-stall"
via = "nominal"

[[check]]
name = "complete"
kind = "nominal-completion"
assume = ["in_h2o", "out_h2o", "end_*", "dt_col", "ok_col", "wrn_btr"]
''')
    cert = tmp_path / "base" / "certificate.json"
    r = CliRunner().invoke(main, ["certify", str(tmp_path / "p.toml"), "--baseline", str(cert), "--write", "--quiet"],
                           catch_exceptions=False)
    doc = json.loads(cert.read_text())
    verdicts = {c["name"]: c["verdict"] for c in doc["checks"]}
    assert verdicts["recoverable"] == verdicts["stall"] == verdicts["stall-nominal"] == "pass", (verdicts, r.output)
    items = {i.name: i for i in audit(cert).items}
    passed = [c["name"] for c in doc["checks"] if c["verdict"] == "pass"]
    for name in passed:
        assert items[f"proof {name}"].status == "ok", items[f"proof {name}"]
    # the two no-stall proofs swapped: one is about the nominal region only, the other about every state
    by = {c["name"]: c for c in doc["checks"]}
    by["stall"]["proof"], by["stall-nominal"]["proof"] = by["stall-nominal"]["proof"], by["stall"]["proof"]
    # and the proof of the recoverable check removed
    del by["recoverable"]["proof"]
    cert.write_text(json.dumps(doc))
    items = {i.name: i for i in audit(cert).items}
    assert items["proof stall"].status == "failed" and "via" in items["proof stall"].message, items["proof stall"]
    assert items["proof stall-nominal"].status == "failed"
    assert items["proof recoverable"].status == "failed" and "carries no proof" in items["proof recoverable"].message


# ---------------------------------------------------------------- the checker's grouping of rows

from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=60, derandomize=True, deadline=None)
@given(st.lists(st.integers(1, 5), min_size=1, max_size=6).flatmap(
    lambda sizes: st.tuples(st.just(sizes), st.lists(st.tuples(*[st.integers(0, s - 1) for s in sizes]),
                                                     min_size=1, max_size=40))))
def test_rows_are_grouped_by_their_entries(case):
    """The checker's mixed-radix grouping of the rows (without their battery) puts equal rows together."""
    sizes, rows = case
    _same_groups(np.array(rows, dtype=np.int32).reshape(len(rows), len(sizes)), sizes)


def _same_groups(a, sizes):
    """Equal rows share a group, different ones do not, and every group names its first row."""
    from verifier.mission.replan_certificate import _parts

    first, part = _parts(a, sizes)
    rows = [tuple(r) for r in a.tolist()]
    firsts = {}
    for i, r in enumerate(rows):
        firsts.setdefault(r, i)
    assert len(first) == len(firsts)
    assert [first[part[i]] for i in range(len(rows))] == [firsts[r] for r in rows]


def test_wide_rows_are_renumbered_before_the_key_overflows():
    rng = np.random.default_rng(16)
    sizes = [1 << 20] * 8  # a key of 160 bits
    _same_groups(rng.integers(0, 3, size=(500, 8)).astype(np.int32) * (1 << 18), sizes)  # entries 0, 2^18, 2^19


def test_a_state_listed_twice_is_rejected(small, tmp_path):
    _out, path = small["energy-safe"]

    def twice(doc):
        rows = _rows(doc)
        _set_rows(doc, np.vstack([rows, rows[-1:]]))

    v = validate_certificate(_tampered(path, tmp_path, twice))
    assert not v.valid and not _checks(v)["states"].ok and "twice" in _checks(v)["states"].message


# ---------------------------------------------------------------- mission-reachable with a battery

def _reach(folder, mission, battery, resolution="1.0", monitor="false", **extra):
    opts = {"policy": str(AUV / "manager.toml"), "mission": str(mission), "environment": "vehicle",
            "battery": battery, "resolution": resolution, "tolerance": "0.1", "monitor": monitor, "margin": "upper",
            "consumption": str(CONSUMPTION), **extra}
    spec = CheckSpec("reach", "mission-reachable", (AUV / "auv.wmod").resolve(), opts)
    return run_mission_check(spec, load_model(spec.model), Context(certificate_dir=Path(folder)))


@pytest.fixture(scope="module")
def reach(tmp_path_factory):
    """The two-phase mission: 2 units reach the plan's end (the replanner drops phase 2), 1 unit reaches it only in
    the abstraction; fig6_3 with 11 units and the monitor: the warning is forced at once, the plan's end unreachable
    with nominal events (16 states)."""
    tmp = tmp_path_factory.mktemp("replan-reach")
    two = tmp / "two.txt"
    two.write_text(TWO_PHASES)
    return {"pass": _reach(tmp, two, "2"), "spurious": _reach(tmp, two, "1"),
            "fail": _reach(tmp, FIG63, "11", monitor="true")}


def test_a_reachable_pass_is_a_replayed_realisable_witness(reach):
    out = reach["pass"]
    assert out.verdict == "pass" and out.error is None and out.replayed is True, (out.error, out.replay_message)
    d = out.result.details
    assert out.result.proof is None  # a pass is its witness, no certificate
    assert d["witness_length"] == len(d["witness"]) == len(d["witness_trace"]["steps"]) > 0
    assert d["witness_replans"] and d["witness_energy_exact"][0] <= d["witness_energy_exact"][1]
    assert d["witness_trace"]["claim"]["kind"] == "reached"


def test_a_witness_only_the_abstraction_has_is_unknown_not_pass(reach):
    out = reach["spurious"]
    assert out.verdict == "unknown" and "realisable" in out.result.reason


def _energy_sim(mission, battery, monitor):
    from verifier.mission.energy_replay import build_energy_simulator

    return build_energy_simulator(AUV / "auv.wmod", AUV / "manager.toml", mission, CONSUMPTION, battery=battery,
                                  resolution=1.0, tolerance=0.1, margin="upper", monitor=monitor,
                                  environment="vehicle")


def test_a_tampered_witness_is_refuted(reach, tmp_path):
    """The battery simulator, built from the files alone, replays the witness; a changed battery, plan or goal is
    refuted."""
    wit = reach["pass"].result.details["witness_trace"]
    two = tmp_path / "two.txt"
    two.write_text(TWO_PHASES)
    sim = _energy_sim(two, 2.0, False)
    conf = sim.confirm(wit["steps"], wit["claim"], initial=wit["initial"])
    assert conf, conf.message
    steps = [dict(st, states=dict(st["states"])) for st in wit["steps"]]
    steps[-1]["states"]["battery"] = "[9, 9]"
    assert not sim.confirm(steps, wit["claim"], initial=wit["initial"])
    assert not sim.confirm(wit["steps"][:-1], wit["claim"], initial=wit["initial"])  # the goal not yet reached
    assert not sim.confirm(wit["steps"], dict(wit["claim"], goal="goal == none"), initial=wit["initial"])
    # a fault on the way is not a nominal witness
    faulty = [{"event": "er_m", "issuer": "environment"}] + list(wit["steps"])
    assert not sim.confirm(faulty, wit["claim"], initial=wit["initial"])


def test_an_unreachable_goal_has_a_closure_certificate(reach, tmp_path):
    out = reach["fail"]
    assert out.verdict == "fail" and out.error is None and out.replayed is True
    path = Path(out.result.proof.certificate)
    v = validate_certificate(path)
    assert v.valid, v.message
    c = _checks(v)
    assert "unreachable" in c["property"].message
    doc = json.loads(path.read_text())
    assert doc["property"]["kind"] == "mission-reachable" and doc["joint"]["via"] == "nominal"
    assert doc["property"]["predicate"] == "goal == plan" and doc["states"]["count"] == out.result.states

    # the goal of another check (true at the start) is not unreachable
    v = validate_certificate(_tampered(path, tmp_path, lambda d: d["property"].update(predicate="goal == none")))
    assert not v.valid and _checks(v)["consecution"].ok and not _checks(v)["property"].ok
    # closed under the nominal events only: not under every one
    v = validate_certificate(_tampered(path, tmp_path, lambda d: d["joint"].update(via="any")))
    assert not v.valid and not _checks(v)["consecution"].ok
    doc0 = json.loads(path.read_text())
    init = _initial_row(doc0)
    victim = next(i for i in range(doc0["states"]["count"]) if i != init)
    v = validate_certificate(_tampered(path, tmp_path, lambda d: _set_rows(d, np.delete(_rows(d), victim, axis=0))))
    assert not v.valid and not _checks(v)["consecution"].ok


@pytest.mark.slow
def test_audit_replays_battery_traces_and_binds_the_reachable_proof(tmp_path):
    """certify + audit: the counterexample of a battery fail and the witness of a battery mission-reachable pass are
    replayed by the battery simulator on the certified copies; the unreachable goal's certificate is bound to the
    check; a missing proof or a tampered witness fails the audit."""
    from click.testing import CliRunner

    from verifier.checks.certify import audit
    from verifier.cli import main

    two = tmp_path / "two.txt"
    two.write_text(TWO_PHASES)
    (tmp_path / "p.toml").write_text(f'''model = "{AUV / 'auv.wmod'}"
[defaults]
mission = "{FIG63}"
consumption = "{CONSUMPTION}"
policy = "{AUV / 'manager.toml'}"
environment = "vehicle"
resolution = "1.0"
tolerance = "0.1"
margin = "upper"
monitor = "true"

[[check]]
name = "unsafe"
kind = "energy-safe"
battery = "4"

[[check]]
name = "unreachable"
kind = "mission-reachable"
battery = "11"

[[check]]
name = "reachable"
kind = "mission-reachable"
mission = "{two}"
battery = "2"
monitor = "false"
''')
    cert = tmp_path / "base" / "certificate.json"
    r = CliRunner().invoke(main, ["certify", str(tmp_path / "p.toml"), "--baseline", str(cert), "--write", "--quiet"],
                           catch_exceptions=False)
    doc = json.loads(cert.read_text())
    verdicts = {c["name"]: c["verdict"] for c in doc["checks"]}
    assert verdicts == {"unsafe": "fail", "unreachable": "fail", "reachable": "pass"}, (verdicts, r.output)
    items = {i.name: i for i in audit(cert).items}
    for name in ("counterexample unsafe", "counterexample unreachable", "proof unreachable", "witness reachable"):
        assert items[name].status == "ok", items[name]
    by = {c["name"]: c for c in doc["checks"]}
    del by["unreachable"]["proof"]
    steps = by["reachable"]["details"]["witness_trace"]["steps"]
    steps[-1]["states"]["battery"] = "[9, 9]"
    cert.write_text(json.dumps(doc))
    items = {i.name: i for i in audit(cert).items}
    assert items["proof unreachable"].status == "failed" and "carries no proof" in items["proof unreachable"].message
    assert items["witness reachable"].status == "failed"
