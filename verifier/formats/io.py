"""One entry point for every model format: :func:`read_model` and :func:`write_model`.

Design note
-----------
Formats
    :data:`FORMATS` is the registry: a name, what the format is, its file
    extensions, whether a file holds one automaton or a model, its reader and
    its writer.  Each format has its own module, with a design note naming
    the format's documentation and the versions covered:

    ==========  ===========================  ==================  ==========================================
    name        format                       extensions          module
    ==========  ===========================  ==================  ==========================================
    wmod        Waters module                ``.wmod``           :mod:`verifier.formats.wmod`
    wdes        Waters product DES (read)    ``.wdes``           :mod:`verifier.formats.wmod`
    supremica   Supremica project            ``.xml``            :mod:`verifier.formats.supremica`
    faudes      libFAUDES generator(s)       ``.gen``            :mod:`verifier.formats.faudes`
    umdes       UMDES / DESUMA machine       ``.fsm``            :mod:`verifier.formats.umdes`
    tct-ads     TCT ASCII DES                ``.ads``            :mod:`verifier.formats.tct`
    tct-des     TCT / PiTCT binary DES       ``.des``            :mod:`verifier.formats.tct`
    cif         CIF (Eclipse ESCET) subset   ``.cif``            :mod:`verifier.formats.cif`
    ==========  ===========================  ==================  ==========================================

    (extensions compare case-insensitively: TCT writes ``.ADS`` and ``.DES``).

Chosen by extension, checked by content
    :func:`detect_format` tells the format from the content (the root element
    of an XML document, the first token of a libFAUDES file, the headers of a
    TCT file, the signature of a binary DES, the first lines of a UMDES
    machine, the first keyword of a CIF file).  A file whose extension names
    one format and whose content looks like another is refused with a message
    naming both (``the file is named .wmod (Waters module) but its content is
    a libFAUDES generator (.gen)``); content that looks like nothing known is
    handed to the extension's reader, whose errors name the line.  Without a
    known extension (``.xml`` is shared, or none) the content decides.
Folders
    A directory is a model too: every file with a known extension in it (not
    in sub-folders), in name order, gives its components; events shared by
    name across the files must agree on their kinds.  This is how models of
    the one-automaton formats (UMDES ``.fsm``, TCT ``.ads``/``.des``) are kept;
    :func:`write_model` of a model of several automata to such a format
    writes a folder, one file per automaton, named after it.
Writing
    :func:`write_model` returns a :class:`WriteReport`: the files written and
    the warnings -- one line for each thing the target format cannot express
    (observability, kinds, propositions other than the marking, events that
    label no transition in TCT, names it had to change) -- so that nothing is
    dropped silently.  Files are written atomically (a temporary file and a
    rename).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ModelError
from ..fileio import OutputError, open_atomic
from ..model.automaton import MARKING, Event, EventKind
from ..model.model import Model
from . import sniff
from .common import EventTable, Notes, atomic_write, located_error
from .text import decode_text
from .wmod import Utf8Writer, read_wdes, read_wmod, wmod_bytes, write_wmod_stream
from .xmlsafe import local_name, parse_xml, read_bytes

__all__ = ["FORMATS", "Format", "WriteReport", "detect_format", "format_for_path", "read_model", "write_model",
           "load_model"]


@dataclass(frozen=True)
class Format:
    """A model format of the registry :data:`FORMATS`.

    Attributes
    ----------
    name : str
    title : str
        What it is, for messages.
    extensions : tuple of str
        Lower-case, with the dot.
    single : bool
        A file holds one automaton (a model of several is a folder).
    reader : callable
        ``reader(path, data, warnings=...) -> Model``.
    writer : callable or None
        ``writer(model) -> (bytes, Notes)`` (``single``: ``writer(model) ->
        ([(automaton, bytes)], Notes)``); None: not written.
    """

    name: str
    title: str
    extensions: tuple[str, ...]
    single: bool
    reader: Callable[..., Model]
    writer: Callable | None = None
    #: ``stream(model, binary_file) -> Notes``: writes the file piece by piece (large models), or None
    stream: Callable | None = None

    def describe(self) -> str:
        return f"{self.title} ({self.extensions[0]})" if self.extensions else self.title


def _read_wmod(path, data, warnings=None, limits=None, params=None):
    return read_wmod(path, data, limits=limits, params=params)


def _read_wdes(path, data, warnings=None, limits=None):
    return read_wdes(path, data)


# The readers and writers of the other formats import their module when first called: a check of a
# Waters module loads no other reader (start-up, issue 18; a test holds it).

def _read_supremica(path, data, warnings=None, limits=None):
    from .supremica import read_supremica

    return read_supremica(path, data)


def _write_supremica(model):
    from .supremica import supremica_bytes

    return supremica_bytes(model)


def _read_faudes(path, data, warnings=None, limits=None):
    from .faudes import read_faudes

    return read_faudes(path, data, warnings=warnings)


def _write_faudes(model):
    from .faudes import faudes_bytes

    return faudes_bytes(model)


def _read_umdes(path, data, warnings=None, limits=None, table=None):
    from .umdes import read_umdes

    return read_umdes(path, data, warnings=warnings, table=table)


def _umdes_bytes(automaton, notes):
    from .umdes import umdes_bytes

    return umdes_bytes(automaton, notes)


def _read_ads(path, data, warnings=None, limits=None, table=None):
    from .tct import read_ads

    return read_ads(path, data, warnings=warnings, table=table)


def _read_des(path, data, warnings=None, limits=None, table=None):
    from .tct import read_des

    return read_des(path, data, warnings=warnings, table=table)


def _ads_bytes(automaton, codes, notes):
    from .tct import ads_bytes

    return ads_bytes(automaton, codes, notes)


def _des_bytes(automaton, codes, notes):
    from .tct import des_bytes

    return des_bytes(automaton, codes, notes)


def _read_cif(path, data, warnings=None, limits=None):
    from .cif import read_cif

    return read_cif(path, data, warnings=warnings)


def _write_cif(model):
    from .cif import cif_bytes

    return cif_bytes(model)


def _write_wmod(model):
    return wmod_bytes(model), Notes()


def _stream_wmod(model, fh):
    return write_wmod_stream(model, Utf8Writer(fh))


def _single(one):
    def write(model):
        notes = Notes()
        return [(a, one(a, notes)[0]) for a in model.components], notes

    return write


def _tct_writer(one):
    def write(model):
        from .tct import event_codes

        notes = Notes()
        codes = event_codes([e for a in model.components for e in a.events])
        shown = ", ".join(f"{n}={c}" for n, c in list(codes.items())[:4])
        if any(n != str(c) for n, c in codes.items()):
            notes.warn(f"TCT events are integer codes (odd = controllable): {shown}"
                       + (f" and {len(codes) - 4} more" if len(codes) > 4 else "")
                       + " -- the names are kept where TCT does not look")
        return [(a, one(a, codes, notes)[0]) for a in model.components], notes

    return write


FORMATS: dict[str, Format] = {
    "wmod": Format("wmod", "Waters module", (".wmod",), False, _read_wmod, _write_wmod, _stream_wmod),
    "wdes": Format("wdes", "Waters product DES", (".wdes",), False, _read_wdes, None),
    "supremica": Format("supremica", "Supremica project", (".xml",), False, _read_supremica, _write_supremica),
    "faudes": Format("faudes", "libFAUDES generator", (".gen",), False, _read_faudes, _write_faudes),
    "umdes": Format("umdes", "UMDES/DESUMA machine", (".fsm",), True, _read_umdes, _single(_umdes_bytes)),
    "tct-ads": Format("tct-ads", "TCT ASCII DES", (".ads",), True, _read_ads, _tct_writer(_ads_bytes)),
    "tct-des": Format("tct-des", "TCT binary DES", (".des",), True, _read_des, _tct_writer(_des_bytes)),
    "cif": Format("cif", "CIF specification", (".cif",), False, _read_cif, _write_cif),
}
_BY_EXTENSION = {ext: f.name for f in FORMATS.values() for ext in f.extensions if ext != ".xml"}
_BY_ROOT = {"Module": "wmod", "ModuleSequence": "wmod", "ProductDES": "wdes", "Automata": "supremica"}


def _sniff(data: bytes) -> str | None:
    """The format ``data`` looks like, from its content alone, or None."""
    des = sniff.looks_like_des(data)
    if des is not None:
        return "tct-des"
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return None
    head = text[:20000]
    if sniff.looks_like_faudes(head):
        return "faudes"
    stripped = head.lstrip()
    if stripped.startswith("<"):
        body = re.sub(r"<\?.*?\?>|<!--.*?-->|<!DOCTYPE[^>]*>", "", head, flags=re.S).lstrip()
        m = re.match(r"<(?:[\w.-]+:)?([\w.-]+)", body)
        return _BY_ROOT.get(m.group(1)) if m else "xml"
    if sniff.looks_like_ads(head):
        return "tct-ads"
    if sniff.looks_like_umdes(head):
        return "umdes"
    if sniff.looks_like_cif(head):
        return "cif"
    return None


def format_for_path(path: str | Path, format: str | None = None) -> Format:
    """The format a file is written in: ``format``, else the one its extension names.

    Raises
    ------
    ModelError
        An unknown format name, or an extension no format has (the message
        lists the known ones).
    """
    if format is not None:
        f = FORMATS.get(format)
        if f is None:
            raise ModelError(f"unknown format '{format}' (known: {', '.join(FORMATS)})", file=str(path))
        return f
    ext = Path(path).suffix.lower()
    name = _BY_EXTENSION.get(ext) or ("supremica" if ext == ".xml" else None)
    if name is None:
        known = ", ".join(sorted({e for f in FORMATS.values() if f.writer for e in f.extensions}))
        raise ModelError(f"cannot tell the format of '{ext or 'no extension'}' files: give one of the extensions "
                         f"{known}", file=str(path))
    return FORMATS[name]


def detect_format(path: str | Path, data: bytes | None = None) -> str:
    """The format name (a key of :data:`FORMATS`) of the file ``path``.

    Raises
    ------
    ModelError
        Unreadable file, content that contradicts the extension, or content
        of no known format under an extension that names none.
    """
    path = str(path)
    if data is None:
        data = read_bytes(path)
    ext = Path(path).suffix.lower()
    by_ext = _BY_EXTENSION.get(ext)
    sniffed = _sniff(data)
    if sniffed == "xml":
        root = parse_xml(path, data).getroot()
        tag = local_name(root)
        if by_ext in (None, "wmod", "wdes", "supremica"):
            known = ", ".join(f"<{t}>" for t in _BY_ROOT)
            raise ModelError(f"unknown model format: root element <{tag}> (expected one of {known}, or a libFAUDES "
                             "<Generator>)", file=path, line=root.sourceline)
        sniffed = None
    if by_ext is not None and sniffed is not None and sniffed != by_ext:
        if by_ext in ("wmod", "wdes") and sniffed in ("wmod", "wdes", "supremica"):
            root = parse_xml(path, data).getroot()
            raise ModelError(f"the file is named {ext} but holds a <{local_name(root)}> document "
                             f"({FORMATS[sniffed].title})", file=path, line=root.sourceline)
        raise ModelError(f"the file is named {ext} ({FORMATS[by_ext].title}) but its content is a "
                         f"{FORMATS[sniffed].describe()}: rename it, or give --from {sniffed}", file=path)
    if by_ext is not None:
        return by_ext
    if sniffed is not None:
        return sniffed
    if ext == ".xml":
        parse_xml(path, data)  # says what is wrong with the XML
    try:
        decode_text(data, path, "file", error=located_error(path))
    except ModelError:
        raise ModelError("unknown model format: the file is binary and no known DES format", file=path) from None
    known = ", ".join(f.describe() for f in FORMATS.values())
    raise ModelError(f"unknown model format: the content is none of {known}", file=path)


def read_model(path: str | Path, data: bytes | None = None, *, format: str | None = None, limits=None,
               warnings: list | None = None, params=None) -> Model:
    """Read a model in any supported format, or a folder of model files.

    Parameters
    ----------
    path : str or Path
        A file, or a directory (every model file in it, in name order).
    data : bytes, optional
        The content, if already in memory (``path`` then names it).
    format : str, optional
        Force a format (a key of :data:`FORMATS`) instead of detecting it.
    limits : verifier.resources.Limits, optional
        Deadline and memory guard of the compilation of a Waters module (the
        other formats hold compiled automata: reading them is linear in the
        file's size and needs no deadline).
    warnings : list, optional
        Receives a line for each thing read that the verifier has no
        counterpart for (vocal outputs of TCT, forcible flags of libFAUDES ...).
    params : mapping, optional
        Values of a Waters module's parameters (``{"N": 20}``); the other
        formats hold no parameters (an error if given).

    Returns
    -------
    Model

    Raises
    ------
    ModelError
        As the chosen reader raises, or on an unknown format.
    LimitReached
        ``limits`` exceeded while compiling a Waters module.

    Examples
    --------
    >>> m = read_model("models/waters/simple/cell.wmod")  # doctest: +SKIP
    >>> len(m.components)  # doctest: +SKIP
    7
    """
    path = str(path)
    if data is None and _is_dir(path):
        if params:
            raise ModelError("module parameters apply to one Waters module (.wmod), not to a folder of models", file=path)
        return _read_folder(path, format, limits, warnings)
    if data is None:
        data = read_bytes(path)
    if format is None:
        format = detect_format(path, data)
    f = FORMATS.get(format)
    if f is None:
        raise ModelError(f"unknown format '{format}' (known: {', '.join(FORMATS)})", file=path)
    if params:
        if f.reader is not _read_wmod:
            raise ModelError(f"module parameters ({', '.join(params)}) apply to Waters modules (.wmod); "
                             f"this file is {f.describe()}", file=path)
        return f.reader(path, data, warnings=warnings, limits=limits, params=params)
    return f.reader(path, data, warnings=warnings, limits=limits)


def _is_dir(path: str) -> bool:
    try:
        return Path(path).is_dir()
    except (OSError, ValueError):
        return False


def _read_folder(path: str, format, limits, warnings) -> Model:
    try:
        entries = sorted(p for p in Path(path).iterdir() if p.suffix.lower() in _BY_EXTENSION or p.suffix.lower()
                         == ".xml")
    except OSError as exc:
        raise ModelError(f"cannot list the folder: {exc.strerror or exc}", file=path) from None
    files = [p for p in entries if p.is_file()]
    if not files:
        known = ", ".join(sorted(_BY_EXTENSION))
        raise ModelError(f"the folder holds no model file (extensions {known})", file=path)
    table = EventTable(lambda r, line=None, automaton=None: ModelError(r, file=path, line=line, automaton=automaton))
    comps, lines, names = [], {}, {}
    for p in files:
        data = read_bytes(str(p))
        fmt = format or detect_format(str(p), data)
        m = FORMATS[fmt].reader(str(p), data, warnings=warnings, limits=limits)
        for a in m.components:
            if a.name in names:
                raise ModelError(f"two automata are named '{a.name}' (in {names[a.name]} and {p.name})", file=path)
            names[a.name] = p.name
            for e in a.events:
                table.add(e.name, e.kind, e.observable, where=f"in {p.name}", automaton=a.name)
            comps.append(a)
            lines[a.name] = 1
    events = dict(table.events)
    for a in comps:
        for prop in a.propositions:
            events.setdefault(prop, Event(prop, EventKind.PROPOSITION))
    events[MARKING] = Event(MARKING, EventKind.PROPOSITION)
    return Model(Path(path).name, events, tuple(comps), source=path, lines=lines)


@dataclass
class WriteReport:
    """What :func:`write_model` wrote.

    Attributes
    ----------
    format : str
        The format written (a key of :data:`FORMATS`).
    files : list of str
        The files written (one, or one per automaton in a folder).
    warnings : list of str
        What the format could not express, one line each.
    notes : Notes
        The warnings and the names changed (for tests and tools mapping names back).
    """

    format: str
    files: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    notes: Notes = field(default_factory=Notes)

    def to_json(self) -> dict:
        return {"format": self.format, "files": list(self.files), "warnings": list(self.warnings)}


def write_model(model: Model, path: str | Path, *, format: str | None = None) -> WriteReport:
    """Write ``model`` to ``path`` in the format its extension (or ``format``) names.

    A model of several automata in a one-automaton format (``.fsm``,
    ``.ads``, ``.des``) needs ``path`` to be a folder (existing, or with no
    extension: it is created), where each automaton gets its file.

    Returns
    -------
    WriteReport
        The files written and the warnings (what the format cannot express).

    Raises
    ------
    ModelError
        An unknown extension or format, a format that is read only, a model
        of several automata for a one-automaton file, a write that fails.
    """
    path = Path(path)
    folder = _is_dir(str(path)) or (format is not None and not path.suffix)
    fmt = format_for_path(path, format)
    if fmt.writer is None:
        writable = ", ".join(f.name for f in FORMATS.values() if f.writer)
        raise ModelError(f"{fmt.title} files are read, not written (formats written: {writable})", file=str(path))
    report = WriteReport(fmt.name)
    if fmt.single:
        if len(model.components) != 1 and not folder:
            raise ModelError(f"a {fmt.extensions[0]} file holds one automaton and the model has "
                             f"{len(model.components)}: write a folder (verifier convert IN FOLDER --to {fmt.name}, "
                             "one file per automaton) or choose a format that holds a model", file=str(path))
        files, notes = fmt.writer(model)
        if folder:
            try:
                path.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise ModelError(f"cannot create the folder: {exc.strerror or exc}", file=str(path)) from None
            from ..paths import safe_filename

            taken: set[str] = set()
            for a, data in files:
                stem = safe_filename(a.name) or "automaton"
                k, base = 2, stem
                while stem.lower() in taken:
                    stem = f"{base}_{k}"
                    k += 1
                taken.add(stem.lower())
                if stem != a.name and fmt.name == "umdes":
                    notes.warn(f"the automaton '{a.name}' is written as {stem}{fmt.extensions[0]}; UMDES machines are "
                               "named by their file, so it is read back as '" + stem + "'")
                    notes.components[a.name] = stem
                target = path / f"{stem}{fmt.extensions[0].upper() if fmt.name.startswith('tct') else fmt.extensions[0]}"
                atomic_write(target, data)
                report.files.append(str(target))
        else:
            (a, data), = files
            if fmt.name == "umdes" and a.name != path.stem:
                notes.warn(f"UMDES machines are named by their file: '{a.name}' is read back as '{path.stem}'")
                notes.components[a.name] = path.stem
            atomic_write(path, data)
            report.files.append(str(path))
    else:
        if folder:
            raise ModelError(f"a {fmt.title} is one file: give a file name ending in {fmt.extensions[0]}",
                             file=str(path))
        if fmt.stream is not None:  # written piece by piece into the atomic temporary file
            try:
                with open_atomic(path) as fh:
                    notes = fmt.stream(model, fh)
            except OutputError as exc:
                raise ModelError(str(exc).split(": ", 1)[-1], file=str(path)) from None
        else:
            data, notes = fmt.writer(model)
            atomic_write(path, data)
        report.files.append(str(path))
    report.notes = notes
    report.warnings = list(notes.warnings)
    return report


_MODEL_CACHE: dict[tuple, tuple[float, int, Model]] = {}


def load_model(path: str | Path, limits=None, params=None) -> Model:
    """:func:`read_model`, cached by path, parameters, modification time and size (models are immutable).

    The property-file runner reads a model once for all the checks that name it.
    ``limits`` bound the compilation (deadline, memory guard):
    :class:`~verifier.errors.LimitReached` when exceeded.
    """
    path = Path(path)
    try:
        st = path.stat()
        stamp = (st.st_mtime, st.st_size)
    except (OSError, ValueError):  # the read below says what is wrong
        stamp = (-1.0, -1)
    key = (path, tuple(sorted((n, str(v)) for n, v in (params or {}).items())))
    hit = _MODEL_CACHE.get(key)
    if hit and hit[:2] == stamp:
        return hit[2]
    model = read_model(path, limits=limits, params=params)
    _MODEL_CACHE[key] = (*stamp, model)
    return model
