"""Property-based tests: random small missions on the AUV.

The corrected policy passes every check on every mission (the tests draw
phases of one or two tasks with random bathymetry / camera / CTD payloads);
on the thesis policy every failure comes with a counterexample that the
simulator confirms; and the explicit engine and the simulator agree on the
size of the joint system.
"""

from __future__ import annotations


import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from manager_models import mission_text, simulator_counts
from test_mission_checks import CORRECTED, KINDS, THESIS, _props, _run, _setup_of

payloads = st.tuples(st.integers(0, 1), st.integers(0, 1), st.integers(0, 1), st.just(0))
missions = st.lists(st.lists(payloads, min_size=1, max_size=2), min_size=1, max_size=2)
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
                derandomize=True)


@settings(max_examples=6, **SETTINGS)
@given(missions)
def test_corrected_policy_passes_every_check_on_random_missions(tmp_path, phases):
    res = _run(_props(tmp_path, CORRECTED, mission_text(phases)))
    bad = {k: (o.verdict, o.error, o.result and o.result.reason) for k, o in res.items() if o.verdict != "pass"}
    assert not bad, (phases, bad)


@settings(max_examples=3, **SETTINGS)
@given(missions)
def test_thesis_policy_failures_are_confirmed_by_the_simulator(tmp_path, phases):
    res = _run(_props(tmp_path, THESIS, mission_text(phases)))
    for k, o in res.items():
        assert o.error is None, (k, o.error)
        if o.verdict == "fail":
            assert o.replayed, k
    assert res["recoverable"].verdict == "fail" and res["nominal-completion"].verdict == "pass"


@pytest.mark.slow
@settings(max_examples=4, **SETTINGS)
@given(missions)
def test_engine_and_simulator_agree_on_random_missions(tmp_path, phases):
    pf = _props(tmp_path, CORRECTED, mission_text(phases), checks=[KINDS[1]])
    o = _run(pf, "recoverable")
    sim = _setup_of(pf.checks[0]).simulator(("in_h2o", "out_h2o", "end_*", "dt_col", "ok_col"))
    assert simulator_counts(sim) == (o.result.states, o.result.transitions)
