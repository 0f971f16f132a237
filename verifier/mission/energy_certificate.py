"""Certificates of SAT proofs with the battery and the replanner, and their checker (issue 16).

Design note
-----------
Idea
    A pass of ``energy-safe`` or ``mission-invariant`` with a battery on the
    SAT engine (:mod:`verifier.checks.mission_replan_sat`), and a fail of
    ``mission-reachable`` (the goal proved unreachable: the property is "not
    goal", ``property.predicate`` the goal), is an IC3
    inductive invariant of the encoding of
    :mod:`verifier.mission.energy_encoding`: CNF over atoms ``(component,
    state)`` -- the automata, ``whereabouts`` (``w<code>``), ``battery.low``
    and ``battery.high`` (``exhausted``, then the levels) and ``manager``
    (``<plan>|mode|stage|pos|task|goal``, the plan as its phase order, so the
    names do not depend on the order the variants were compiled in).
    :func:`energy_certificate` writes it in the format of
    :mod:`verifier.sat.certificate` (``proof.kind = "invariant"``) with the
    ``joint`` section of the explicit engine's battery certificates
    (:mod:`verifier.mission.replan_certificate`: policy, mission, consumption
    and environment files with their SHA-256, plan order, supervisors,
    nominal events, the ``battery`` table), so ``verifier certificate audit``
    binds it to the check exactly as it binds those.

The checker (:func:`validate_energy`; what it trusts)
    It rebuilds the system from the hashed files alone: the closed loop
    (:func:`verifier.mission.system.build_closed_loop`), the energy model
    (the consumption file and the certified figures), the
    :class:`~verifier.mission.replan.ReplanSystem` (variants, tables, the
    planner's decisions) and the encoding, then checks with a fresh solver of
    another backend (literals ``[component, state, false]`` and, from IC3's
    group widening, ``[component, state, true]``): ``init`` (every clause true in the initial state),
    ``consecution`` (``Inv and T and not C'`` unsatisfiable for every clause)
    and ``property`` (``Inv and not good`` unsatisfiable).  A certificate
    naming an atom the rebuilt system does not have is rejected.

    What this catches: a changed or swapped input file, a tampered or
    truncated invariant, a wrong battery figure, a solver or IC3 bug.  What it
    does not: the checker shares the encoding with the engine (unlike the
    fixed-plan checker of :mod:`verifier.mission.certificate`, which has its
    own clauses), so an encoding bug would be shared.  The encoding is
    instead tested against the explicit search's reachable states
    (``tests/mission/test_energy_encoding.py``), whose own certificates are
    checked by the reference simulator.

Limitations
    Only IC3 proofs.  The checker recompiles every plan variant (seconds each
    for the AUV).
"""

from __future__ import annotations

from pathlib import Path

from ..sat.certificate import (
    FORMAT,
    VERSION,
    CertificateError,
    Check,
    OpenCertificate,
    open_certificate,
    solve_by,
)
from .generic_certificate import file_entry, hashed_file, joint_components
from .setup import option_list, option_path

__all__ = ["ENERGY_SAT_KINDS", "energy_certificate", "validate_energy"]

#: The kinds with a battery whose SAT proofs carry a certificate.
ENERGY_SAT_KINDS = ("energy-safe", "mission-invariant", "mission-reachable")


def energy_certificate(spec, setup, system, enc, proof, *, via, nominal, predicate, engine) -> dict:
    """The certificate of a SAT proof with a battery (``proof.cubes`` index ``enc.components``)."""
    from ..formats.io import load_model

    comps = enc.components
    cl = setup.cl
    specs_used = [a.name for a in cl.components[cl.n_plants:]]
    if setup.files.get("supervisors") == "local":
        mdl = load_model(spec.model)
        specs_used = [a.name for a in mdl.plants_and_specs(None, option_list(spec, "specs"))[1]]
    e = system.energy
    joint = {
        "policy": file_entry(option_path(spec, "policy")),
        "mission": file_entry(option_path(spec, "mission")),
        "order": ",".join(str(p) for p in system.initial_order),
        "supervisors": setup.files["supervisors"],
        "specifications": specs_used,
        "via": via,
        "nominal": list(nominal),
        "wait_for": [],
        "consumption": file_entry(option_path(spec, "consumption")),
        "battery": {"battery": e.battery, "resolution": e.resolution, "tolerance": e.tolerance,
                    "margin": system.margin, "replanning": system.replanning, "monitor": system.monitor},
    }
    if cl.n_env:
        env = setup.environment
        joint["environment"] = {**file_entry(env.path), "name": env.name, "automata": list(cl.environment_names)}
    return {
        "format": FORMAT,
        "version": VERSION,
        "model": file_entry(spec.model),
        "property": {
            "kind": spec.kind,
            "plants": [a.name for a in cl.components[: cl.n_plants - cl.n_env]],
            "specs": [a.name for a in cl.components[cl.n_plants:]],
            "predicate": predicate,
        },
        "joint": joint,
        "proof": {"kind": str(proof.kind), "k": proof.k, "simple_path": proof.simple_path, "lemmas": proof.lemmas},
        "encoding": dict(enc.describe(), literals="[component, state, true] = the component is in the state; false = "
                         "it is not"),
        "engine": engine,
        # a positive atom (c, q) of a cube is the literal [c, q, false]; a negative one (c, ~q) (IC3's group
        # widening, verifier.sat.encoding.negated_atom) is [c, q, true]
        "clauses": [[[comps[c].name, comps[c].states[q if q >= 0 else ~q], q < 0] for c, q in sorted(cube)]
                    for cube in proof.cubes],
    }


def _number(bat: dict, key: str, path) -> float:
    v = bat.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise CertificateError(f"{path}: 'joint.battery.{key}' must be a number")
    return float(v)


def _flag(bat: dict, key: str, path) -> bool:
    v = bat.get(key)
    if not isinstance(v, bool):
        raise CertificateError(f"{path}: 'joint.battery.{key}' must be true or false")
    return v


def validate_energy(oc: OpenCertificate | str | Path, *, model=None, solver=None):
    """Check a SAT proof with a battery on the system rebuilt from the hashed files (see the module note)."""
    import fnmatch

    from ..errors import VerifierError
    from ..formats.mission import read_mission
    from ..formats.policy import load_policy
    from .energy import EnergyModel
    from ..sat.formula import f_not
    from .energy_encoding import (
        EnergyEncoding,
        battery_predicate_formula,
        energy_safe_formula,
        make_energy_problem,
    )
    from .planner import parse_consumption
    from .replan import ReplanSystem
    from .system import build_closed_loop

    if not isinstance(oc, OpenCertificate):
        oc = open_certificate(oc, model=model, solver=solver)
    if oc.model is None:
        return oc.done(False, "the model file is not the one the certificate was made for")
    cert, path, mdl, checks, done = oc.cert, oc.path, oc.model, oc.checks, oc.done
    checks.append(Check("model", True, f"{oc.where} (SHA-256 {oc.sha256[:16]}...)"))
    prop, joint = cert["property"], cert.get("joint")
    kind = prop["kind"]
    if kind not in ENERGY_SAT_KINDS:
        raise CertificateError(f"{path}: a '{kind}' SAT proof with a battery is not a certificate this checker knows")
    if not isinstance(joint, dict) or not isinstance(joint.get("battery"), dict):
        raise CertificateError(f"{path}: a certificate with a battery needs 'joint' with 'battery'")
    bat = joint["battery"]
    found = {}
    for key in ("policy", "mission", "consumption"):
        p, data = hashed_file(joint.get(key), key, path, checks)
        if p is None:
            return done(False, f"the {key} file is not the one the certificate was made for")
        found[key] = (p, data)
    env_automata, plants, specs, why = joint_components(joint, prop, mdl, path, checks)
    if why is not None:
        return done(False, why)
    margin = bat.get("margin")
    if margin not in ("nominal", "upper"):
        raise CertificateError(f"{path}: 'joint.battery.margin' must be 'nominal' or 'upper'")
    try:
        order = tuple(int(x) for x in str(joint.get("order", "")).split(",") if x.strip())
        if joint.get("supervisors") == "local":
            from ..explicit.modular import local_modular_synthesis

            sups = [loc.supervisor for loc in local_modular_synthesis(plants, specs)]
        else:
            sups = specs
        cl = build_closed_loop(plants, sups, environment=env_automata)
        consumption = parse_consumption(found["consumption"][1].decode("utf-8"), source=found["consumption"][0])
        energy = EnergyModel(consumption, _number(bat, "battery", path), _number(bat, "resolution", path),
                             _number(bat, "tolerance", path))
        system = ReplanSystem(read_mission(found["mission"][0]), load_policy(found["policy"][0]), cl, cl, energy,
                              margin=margin, order=order, replanning=_flag(bat, "replanning", path),
                              monitor=_flag(bat, "monitor", path))
        allowed = None
        if joint.get("via") == "nominal":
            nominal = [str(p) for p in joint.get("nominal", [])]
            allowed = [e.controllable or any(fnmatch.fnmatchcase(e.name, p) for p in nominal) for e in cl.events]
        enc = EnergyEncoding(system, allowed)
        if kind == "energy-safe":
            good = energy_safe_formula(enc)
        else:
            if not isinstance(prop.get("predicate"), str):
                raise CertificateError(f"{path}: a {kind} certificate needs a predicate")
            good = battery_predicate_formula(enc, prop["predicate"])
            if kind == "mission-reachable":  # the goal proved unreachable: "not goal" is the invariant's property
                good = f_not(good)
    except (VerifierError, KeyError, ValueError, UnicodeDecodeError) as exc:
        if isinstance(exc, CertificateError):
            raise
        raise CertificateError(f"{path}: cannot rebuild the joint system with the battery: {exc}") from None
    if list(cl.names[cl.n_plants:]) != list(prop["specs"]):
        checks.append(Check("model", False, "the supervisors differ from the certificate's"))
        return done(False, "the supervisors do not match")
    problem = make_energy_problem(enc, good)
    cidx = {a.name: c for c, a in enumerate(enc.components)}
    cubes = []
    for n, clause in enumerate(cert.get("clauses") or []):
        atoms = []
        for lit in clause:
            if not isinstance(lit, list) or len(lit) != 3 or not isinstance(lit[2], bool):
                checks.append(Check("clauses", False, f"clause {n}: a literal is not [component, state, true/false]"))
                return done(False, "a clause is malformed")
            c = cidx.get(lit[0])
            if c is None:
                checks.append(Check("clauses", False, f"clause {n}: unknown component '{lit[0]}'"))
                return done(False, "a clause names an unknown component")
            try:
                q = enc.components[c].state_index(lit[1])
                atoms.append((c, ~q if lit[2] else q))  # the cube's atom: the literal negated
            except KeyError:
                checks.append(Check("clauses", False, f"clause {n}: '{lit[0]}' has no state '{lit[1]}'"))
                return done(False, "a clause names an unknown state")
        cubes.append(frozenset(atoms))
    init = enc.initial_state()
    bad_init = [n for n, cb in enumerate(cubes) if all(init[c] == q if q >= 0 else init[c] != ~q for c, q in cb)]
    checks.append(Check("init", not bad_init, "every clause holds initially" if not bad_init
                        else f"clause {bad_init[0]} is false initially"))
    if bad_init:
        return done(False, "the invariant does not hold in the initial state")
    from pysat.solvers import Solver

    base = enc.constants() + enc.valid(0) + [enc.clause_lits(cb, 0) for cb in cubes]
    with Solver(name=oc.backend) as s:
        s.append_formula(base + enc.step(0) + enc.valid(1))
        for n, cb in enumerate(cubes):
            if solve_by(s, enc.cube_lits(sorted(cb), 1), oc.deadline):
                checks.append(Check("consecution", False, f"clause {n} is not preserved by a joint transition"))
                return done(False, "the invariant is not inductive")
    checks.append(Check("consecution", True, f"{len(cubes)} clauses inductive"))
    p0, pdefs = enc.formula(problem.good, 0)
    with Solver(name=oc.backend) as s:
        s.append_formula(base + pdefs)
        ok = not solve_by(s, [-p0], oc.deadline)
    checks.append(Check("property", ok, "the invariant implies the property" if ok else "a state of the invariant is bad"))
    return done(ok, "every obligation holds" if ok else "the invariant does not imply the property")
