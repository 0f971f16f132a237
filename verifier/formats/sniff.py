"""What format a model file's content looks like: the sniffers of :func:`verifier.formats.io.detect_format`.

Design note
-----------
Each reader module (:mod:`.tct`, :mod:`.faudes`, :mod:`.umdes`, :mod:`.cif`)
re-exports its format's test from here, so that telling a file's format
imports no reader: a check of a Waters module loads the Waters reader alone
(start-up, issue 18).  These tests look at the first bytes or lines only.
"""

from __future__ import annotations

import re

__all__ = ["looks_like_ads", "looks_like_des", "looks_like_faudes", "looks_like_umdes", "looks_like_cif",
           "CTCT_SIGNATURES", "FAUDES_ROOTS"]

#: The signatures of a CTCT binary DES (after its ``\x1a`` byte) and the bits of its integers.
CTCT_SIGNATURES = {b"Z8^0L;1": 32, b"Z8^0L;2": 64}
#: The root elements of a libFAUDES file.
FAUDES_ROOTS = ("Generator", "GeneratorVector", "SystemVector")


def looks_like_ads(text: str) -> bool:
    """True if ``text`` has a ``State size`` header within its first lines."""
    head = [ln.strip().lower() for ln in text.splitlines()[:40] if ln.strip() and not ln.lstrip().startswith("#")]
    return len(head) >= 2 and head[1].startswith("state size")


def looks_like_des(data: bytes) -> str | None:
    """``"pitct"``, ``"ctct"`` or None: the binary DES flavour ``data`` starts like."""
    if data[:1] and 0x80 <= data[0] <= 0x8F and b"libtct" in data[:64]:
        return "pitct"
    k = data.find(b"\x1a", 0, 4096)
    if k >= 0 and data[k + 1:k + 8] in CTCT_SIGNATURES:
        return "ctct"
    return None


def looks_like_faudes(text: str) -> bool:
    """True if the first markup of ``text`` (past ``%`` comments, XML declaration, DOCTYPE) opens a generator."""
    i, n = 0, len(text)
    while i < n:
        while i < n and text[i].isspace():
            i += 1
        if text.startswith("%", i):
            j = text.find("\n", i)
            i = n if j < 0 else j + 1
        elif text.startswith("<?", i) or text.startswith("<!", i):
            j = text.find(">", i)
            if j < 0:
                return False
            i = j + 1
        else:
            m = re.match(r"<(\w+)[\s>/]", text[i:i + 40])
            return bool(m) and m.group(1) in FAUDES_ROOTS
    return False


def looks_like_umdes(text: str) -> bool:
    """True if ``text`` starts with a state count followed by a ``name 0|1 count`` line."""
    lines = [ln.split() for ln in text.splitlines()[:50] if ln.strip()]
    return (len(lines) >= 2 and len(lines[0]) == 1 and lines[0][0].isdigit()
            and len(lines[1]) == 3 and lines[1][1] in ("0", "1") and lines[1][2].isdigit())


def looks_like_cif(text: str) -> bool:
    """True if the first token of ``text`` past comments is a CIF declaration keyword."""
    t = re.sub(r"//[^\n]*|/\*.*?\*/", " ", text[:4000], flags=re.S).lstrip()
    m = re.match(r"[A-Za-z_]+", t)
    return bool(m) and m.group() in ("controllable", "uncontrollable", "event", "plant", "requirement",
                                     "supervisor", "automaton", "group", "alg", "disc", "const", "import",
                                     "type", "enum", "func", "input", "cont")
