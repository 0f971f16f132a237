"""CLI command ``synth``: a supervisor a user can use, written in the format of the output's extension.

What is written (``--output-kind``)
-----------------------------------
* ``full`` (default): the plants and the monolithic supC;
* ``reduced`` (``--reduce``): the plants and a reduced supervisor
  (:mod:`verifier.explicit.reduction`), whose closed loop with the plants is
  checked against the supC's at run time (languages and marked languages);
  a reduction that fails the check is never written;
* ``local``: the plants and one local supervisor per specification
  (local modular synthesis), with their nonconflict checked;
* ``conditions``: for each controllable event the supC disables somewhere,
  the predicate over plant and specification states under which it is
  disabled (computed by BDDs), as ``.json`` or ``.txt``.

``--engine explicit`` (default) or ``bdd`` computes the supC; a BDD supC is
enumerated into an automaton for the ``full`` and ``reduced`` outputs (up to
``--max-enumerate`` states).  The large outputs are streamed to disk (the
``.wmod`` writer builds no document tree).
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from ..errors import LimitReached, ModelError
from ..formats.io import load_model
from ..formats.text import json_dumps
from ..report.render import ProgressPrinter
from ..resources import Limits
from . import EXIT_FAIL, EXIT_PASS, EXIT_UNKNOWN, command
from .options import param_options, refuse

KINDS = ("full", "reduced", "local", "conditions")
CONDITION_EXTENSIONS = (".json", ".txt")


def _unknown(doc: dict, as_json: bool, reason: str):
    doc["reason"] = reason
    click.echo(json_dumps(doc, indent=2) if as_json else f"unknown: {reason}")
    sys.exit(EXIT_UNKNOWN)


def _bdd_bounds(limit_states, timeout):
    from ..problem import Bounds

    return Bounds(max_states=limit_states, timeout=timeout)


def _write_conditions(path: Path, model_name: str, conds, as_text: bool, care: str = "plants") -> None:
    from ..fileio import write_text_atomic

    where = ("exact where the plants enable the event: the guards alone implement the supervisor"
             if care == "plants" else
             "exact where every component with the event enables it: the specification automata stay in the loop")
    if as_text:
        lines = [f"# disabling conditions of the supC of {model_name}: event -> when the supervisor disables it",
                 f"# ({where}; over states of plants and specifications; verified: the guarded closed loop equals the supC)"]
        for d in conds:
            pred = d.predicate if d.predicate is not None else f"(a BDD of more than {abs(d.cubes)} paths: not printed)"
            lines.append(f"{d.event}: {pred}")
        write_text_atomic(path, "\n".join(lines) + "\n")
    else:
        write_text_atomic(path, json_dumps({"model": model_name, "care": care, "conditions": [
            {"event": d.event, "predicate": d.predicate, "paths": d.cubes if d.predicate is not None else None,
             "components": list(d.components), "plant_only": d.plant_only, "disabled_states": d.states}
            for d in conds]}, indent=2) + "\n")


@command("synth")
@click.argument("model", type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="Write here, in the format the extension names (.wmod, .xml, .gen, .cif; .fsm/.ADS/.DES: "
                   "the supervisor alone; --output-kind conditions: .json or .txt).")
@click.option("--name", default="supC", show_default=True, help="Name of the supervisor component.")
@click.option("--engine", type=click.Choice(["explicit", "bdd"]), default="explicit", show_default=True,
              help="Engine of the monolithic supC.")
@click.option("--output-kind", "kind", type=click.Choice(KINDS), default=None,
              help="What to write: the full supC (default), the reduced supervisor (verified), the local "
                   "modular supervisors, or the disabling conditions.")
@click.option("--reduce", "reduce_", is_flag=True, help="Same as --output-kind reduced.")
@click.option("--care", type=click.Choice(["plants", "loop"]), default="plants", show_default=True,
              help="--output-kind conditions: exact where the plants enable the event (the guards alone "
                   "implement the supervisor), or where plants and specifications do (CIF's default: the "
                   "specification automata stay in the controlled system).")
@click.option("--reduce-timeout", type=click.FloatRange(min=0), default=30.0, show_default=True,
              help="Seconds for the merging step of the reduction (it stops with a sound, less reduced supervisor).")
@click.option("--max-enumerate", type=click.IntRange(min=1), default=2_000_000, show_default=True,
              help="--engine bdd: the most supC states enumerated into an automaton.")
@click.option("--json", "as_json", is_flag=True, help="JSON summary on stdout.")
@click.option("--limit-states", type=click.IntRange(min=1), default=None, help="Stop with 'unknown' (exit 3) beyond this many states.")
@click.option("--timeout", type=click.FloatRange(min=0, min_open=True), default=None, help="Seconds before 'unknown' (exit 3).")
@click.option("--quiet", "-q", is_flag=True, help="No progress on stderr.")
@param_options
def synth_cmd(model, output, name, engine, kind, reduce_, care, reduce_timeout, max_enumerate, as_json, limit_states,
              timeout, quiet, params):
    """Synthesise a supervisor of the model's plants for its specifications and write it.

    A format that holds a model (.wmod, .xml Supremica, .gen libFAUDES, .cif) gets
    the plants and the supervisor(s); a one-automaton format (.fsm, .ADS, .DES) the
    supervisor alone.  What the format cannot express is reported on stderr.
    """
    from ..formats.io import format_for_path

    if reduce_ and kind not in (None, "reduced"):
        raise click.UsageError(f"--reduce and --output-kind {kind} ask for two different outputs")
    kind = "reduced" if reduce_ else (kind or "full")
    refuse({"-o": output}, [("model", model)])
    out_format = None
    if kind == "conditions":
        if output.suffix.lower() not in CONDITION_EXTENSIONS:
            raise ModelError("disabling conditions are written as .json or .txt", file=str(output))
    else:
        out_format = format_for_path(output)  # an unknown extension is refused before any work
        if out_format.writer is None:
            raise ModelError(f"{out_format.title} files are read, not written: choose another extension", file=str(output))
        if kind == "local" and out_format.single:
            raise ModelError(f"a {out_format.extensions[0]} file holds one automaton: the local supervisors need a "
                             "model format (.wmod, .xml, .gen, .cif)", file=str(output))
    limits = Limits.with_timeout(timeout, max_states=limit_states)
    doc: dict = {"model": str(model), "engine": "bdd" if kind == "conditions" else engine, "output_kind": kind,
                 "output": None}
    try:
        m = load_model(model, limits, params=params)
    except LimitReached as exc:  # the compilation of the model ran out of time or memory
        _unknown(doc, as_json, exc.reason)
    if not m.components:
        raise ModelError("the product of no automata is undefined", file=str(model))
    prog = ProgressPrinter.for_terminal(sys.stderr, quiet=quiet or as_json)
    lines: list[str] = []
    warnings: list[str] = []
    parts = None
    if kind == "local":
        parts, ok = _local(m, limits, prog, doc, lines, as_json)
        code = EXIT_PASS if ok else EXIT_FAIL
    else:
        sup, local, code = _monolithic(m, model, engine if kind != "conditions" else "bdd", name, limits, timeout,
                                       limit_states, max_enumerate, prog, doc, lines, as_json, kind, care)
        if kind == "conditions":
            _write_conditions(output, m.name, sup, output.suffix.lower() == ".txt", care)
            doc["output"] = str(output)
            lines.append(f"wrote {output}")
            _finish(doc, lines, warnings, as_json, code)
        if kind == "reduced":
            sup = _reduce(m, sup, local, name, reduce_timeout, limits, doc, lines, as_json)
        parts = [sup] if out_format.single else list(m.plants) + [sup]
        if out_format.single:
            warnings.append(f"a {out_format.extensions[0]} file holds one automaton: the supervisor alone is written")
    prog.clear()
    from ..formats.io import write_model
    from ..model.model import Model

    out_model = Model.from_components(f"{m.name}_{'supC' if kind == 'full' else kind}", parts,
                                      comment=f"{kind} supervisor of {model}")
    written = write_model(out_model, output)
    warnings += written.warnings
    doc["output"] = str(output)
    doc["format"] = written.format
    lines.append(f"wrote {output}")
    _finish(doc, lines, warnings, as_json, code)


def _finish(doc, lines, warnings, as_json, code):
    for w in warnings:
        click.echo(f"warning: {w}", err=True)
    doc["warnings"] = warnings
    click.echo(json_dumps(doc, indent=2) if as_json else "\n".join(lines))
    sys.exit(code)


def _monolithic(m, model, engine, name, limits, timeout, limit_states, max_enumerate, prog, doc, lines, as_json, kind,
                care="plants"):
    """The supC (an automaton and its component states; for ``conditions`` the list of conditions)."""
    if engine == "explicit":
        from ..explicit.synthesis import supcon

        try:
            res = supcon(m.plants, m.specifications, name=name, limits=limits, progress=prog)
        except ModelError as exc:
            raise (exc if exc.file else exc.located(file=model)) from None
        prog.clear()
        doc.update({"K": [res.k_states, res.k_transitions], "K_complete": res.k_complete,
                    "supervisor": None if res.supervisor is None else [res.states, res.transitions],
                    "controllable": res.controllable, "nonblocking": res.nonblocking, "rounds": res.rounds,
                    "seconds": round(res.seconds, 3)})
        if not res.complete:
            _unknown(doc, as_json, res.reason)
        nb = {True: "nonblocking", False: "blocking", None: "explored up to the controllability violations"}
        lines.append(f"K = G || E: {res.k_states:,} states, {res.k_transitions:,} transitions "
                     f"({'controllable' if res.controllable else 'not controllable'}, {nb[res.nonblocking]})")
        if res.supervisor is None:
            _empty(doc, as_json)
        lines.append(f"supC: {res.states:,} states, {res.transitions:,} transitions, {res.rounds} round(s), "
                     f"{res.seconds:.2f} s (explicit)")
        return res.supervisor, res.local, EXIT_PASS
    try:
        from ..bdd.synthesis import disabling_conditions, supcon as bdd_supcon, verify_conditions
    except ImportError as exc:  # dd (CUDD) is an optional dependency
        from ..checks.engines import UnknownEngineError

        raise UnknownEngineError(f"the bdd engine is not available: {exc}") from exc

    b = bdd_supcon(m.plants, m.specifications, _bdd_bounds(limit_states, timeout))
    doc.update({"K": [b.k_states, b.k_transitions], "K_complete": b.complete,
                "supervisor": None if b.states_set is None else [b.states, b.transitions],
                "controllable": b.controllable, "nonblocking": b.nonblocking, "rounds": b.rounds,
                "seconds": round(b.seconds, 3)})
    if not b.complete:
        _unknown(doc, as_json, b.reason)
    lines.append(f"K = G || E: {b.k_states:,} states, {b.k_transitions:,} transitions "
                 f"({'controllable' if b.controllable else 'not controllable'}, "
                 f"{'nonblocking' if b.nonblocking else 'blocking'})")
    if b.states_set is None:
        _empty(doc, as_json)
    lines.append(f"supC: {b.states:,} states, {b.transitions:,} transitions, {b.rounds} round(s), "
                 f"{b.seconds:.2f} s (bdd)")
    if kind == "conditions":
        conds = disabling_conditions(b, care=care)
        check = verify_conditions(b, conds, deadline=limits.deadline)
        doc["conditions"] = len(conds)
        doc["care"] = care
        doc["plant_only"] = sum(d.plant_only for d in conds)
        doc["sizes"] = {"nodes_before": sum(d.nodes_before for d in conds), "nodes": sum(d.nodes for d in conds),
                        "components_before": sum(d.components_before for d in conds),
                        "components": sum(len(d.components) for d in conds),
                        "paths": sum(d.cubes for d in conds if d.cubes >= 0),
                        "unprinted": sum(d.predicate is None for d in conds)}
        doc["verified"] = check.holds
        lines.append(f"disabling conditions: {len(conds)} controllable event(s) disabled somewhere, "
                     f"{doc['plant_only']} of them over plant states only; BDD nodes {doc['sizes']['nodes_before']:,} "
                     f"-> {doc['sizes']['nodes']:,}, components mentioned {doc['sizes']['components_before']} -> "
                     f"{doc['sizes']['components']} (summed over the events)")
        if not check.holds:
            _unknown(doc, as_json, f"the guarded closed loop could not be checked: {check.reason} (nothing written)"
                     if check.holds is None else f"internal error: {check.reason} (nothing written)")
        lines.append(f"closed loop G || E guarded by the conditions = the supC's: verified ({check.reason})")
        return conds, None, EXIT_PASS
    if b.states > max_enumerate:
        _unknown(doc, as_json, f"the BDD supC has {b.states:,} states, more than --max-enumerate {max_enumerate:,} "
                               "to write as an automaton (write --output-kind conditions, or raise the bound)")
    sup, local = b.to_automaton(name, max_states=max_enumerate, with_local=True)
    return sup, local, EXIT_PASS


def _empty(doc, as_json):
    click.echo(json_dumps(doc, indent=2) if as_json else "supC is empty: no supervisor exists (nothing written)")
    sys.exit(EXIT_FAIL)


def _reduce(m, sup, local, name, reduce_timeout, limits, doc, lines, as_json):
    from ..explicit.reduction import reduce_supervisor

    try:
        red = reduce_supervisor(sup, m.plants, local=local, components=list(m.plants) + list(m.specifications),
                                n_plants=len(m.plants), name=name, timeout=reduce_timeout, limits=limits)
    except LimitReached as exc:
        _unknown(doc, as_json, f"reduction: {exc.reason}")
    doc["reduction"] = red.to_json()
    if red.verified is None or not red.verified.holds:
        why = red.verified.reason if red.verified is not None else "not checked"
        _unknown(doc, as_json, f"the reduced supervisor's closed loop could not be checked: {why} (nothing written)")
    ratio = red.states_before / max(1, red.states_after)
    lines.append(f"reduced supervisor: {red.states_after:,} states, {red.transitions_after:,} transitions "
                 f"({ratio:,.1f}x fewer states; projection onto {len(red.projection or ())} component(s): "
                 f"{red.projected_states:,} states; merging {'complete' if red.merge_complete else 'stopped early'}), "
                 f"{red.seconds:.2f} s")
    lines.append("closed loop G || reduced = G || supC (languages and marked languages): verified")
    return red.supervisor


def _local(m, limits, prog, doc, lines, as_json):
    from ..explicit.modular import check_nonconflict, local_modular_synthesis

    locs = local_modular_synthesis(m.plants, m.specifications, limits=limits, progress=prog)
    prog.clear()
    doc["local"] = [loc.to_json() for loc in locs]
    bad = [loc for loc in locs if not loc.complete]
    if bad:
        _unknown(doc, as_json, bad[0].reason)
    empty = [loc.spec.name for loc in locs if loc.supervisor is None]
    if empty:
        doc["reason"] = f"the local supC of {', '.join(empty)} is empty"
        click.echo(json_dumps(doc, indent=2) if as_json else f"{doc['reason']}: no local supervisors (nothing written)")
        sys.exit(EXIT_FAIL)
    sups = [loc.supervisor for loc in locs]
    for loc in locs:
        lines.append(f"local supervisor {loc.supervisor.name}: {loc.s[0]:,} states, {loc.s[1]:,} transitions "
                     f"(plants {' '.join(g.name for g in loc.plants) or '(none)'})")
    nc = check_nonconflict(sups, limits=limits)
    doc["nonconflicting"] = None if nc.verdict.value == "unknown" else nc.holds
    if nc.verdict.value == "unknown":
        lines.append(f"nonconflict of the local supervisors: unknown ({nc.reason})")
        ok = False
    elif nc.holds:
        lines.append("the local supervisors are nonconflicting (their joint action is then the monolithic "
                     "supC's: de Queiroz and Cury)")
        ok = True
    else:
        lines.append("the local supervisors CONFLICT (their product blocks): written anyway; use the full or reduced supC")
        ok = False
    return list(m.plants) + sups, ok
