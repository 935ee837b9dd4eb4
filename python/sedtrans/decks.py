"""Deck rendering: LIGGGHTS input templates in ``inputs/`` become runnable decks.

A template is itself a valid LIGGGHTS script.  Its parameters are the
``variable NAME index VALUE`` lines between the markers
``# --- parameters ---`` and ``# --- end parameters ---``; rendering replaces
their values (every value a scene provides must name one of them, and a
template parameter without a value keeps its default), inlines the
``include FILE`` lines that name other files of ``inputs/`` so the deck stands
alone, and writes a header stating what the deck was made from.  A user can
run the result by hand with ``build/liggghts -in DECK`` and override any
parameter with ``-var NAME VALUE``.

A template may declare *extension points*, parameters that add to the deck
without changing what it does by default: ``extra_records``, a file of
LIGGGHTS commands the deck includes at run time (default ``/dev/null``), and
``extra_fix_keywords``, words appended to a fix line (default empty).
:func:`render` sets them from its explicit arguments ``records`` and
``fix_keywords`` (``inputs/transport.in`` declares both, in its header).
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Mapping, Sequence

from .paths import inputs_dir

__all__ = ["DeckError", "EXTENSION_POINTS", "inputs_dir", "template_parameters", "render", "write_deck"]

_BEGIN, _END = "# --- parameters ---", "# --- end parameters ---"
_VAR = re.compile(r'^(\s*variable\s+)(\w+)(\s+index\s+)("[^"]*"|\S+)(.*)$')
_INCLUDE = re.compile(r"^\s*include\s+(\S+)\s*$")


#: The extension points a template may declare: render's argument -> the template parameter.
EXTENSION_POINTS = {"records": "extra_records", "fix_keywords": "extra_fix_keywords"}
#: Characters a fix keyword may not hold: they would end it, quote it, continue or comment the line.
_NOT_IN_KEYWORD = set('"\'&#')


class DeckError(ValueError):
    """A template is malformed or a value does not fit it."""


def _format(value) -> str:
    if isinstance(value, (list, tuple)):
        # a list becomes one quoted word; ${NAME} then expands to its items
        return '"' + " ".join(_format(v) for v in value) + '"'
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    if not text or any(c.isspace() for c in text):
        raise DeckError(f"value {value!r} is empty or contains white space")
    return text


def _split(text: str, name: str):
    lines = text.splitlines()
    try:
        b, e = lines.index(_BEGIN), lines.index(_END)
    except ValueError:
        raise DeckError(f"template {name} lacks the '{_BEGIN}' / '{_END}' markers") from None
    return lines[:b], lines[b + 1:e], lines[e + 1:]


def _include_target(name: str) -> Path | None:
    """The file of inputs/ an ``include`` line names (as ``contacts.in`` or ``inputs/contacts.in``)."""
    p = Path(name)
    if p.name == name or (len(p.parts) == 2 and p.parts[0] == "inputs"):
        target = inputs_dir() / p.name
        return target if target.is_file() else None
    return None


def _inline(lines, seen=()):
    out = []
    for line in lines:
        m = _INCLUDE.match(line)
        target = _include_target(m.group(1)) if m else None
        if target is not None:
            if target.name in seen:
                raise DeckError(f"include cycle through {target.name}")
            out.append(f"# >>> inlined from inputs/{target.name}")
            out.extend(_inline(target.read_text().splitlines(), (*seen, target.name)))
            out.append(f"# <<< end of inputs/{target.name}")
        else:
            out.append(line)
    return out


def _parameter_lines(lines):
    """Indices of the ``variable NAME index VALUE`` lines inside parameter blocks, by NAME."""
    found, inside = {}, False
    for i, line in enumerate(lines):
        if line == _BEGIN:
            inside = True
        elif line == _END:
            inside = False
        elif inside:
            m = _VAR.match(line)
            if m:
                found.setdefault(m.group(2), i)
    return found


def _inlined(template: str) -> list[str]:
    path = inputs_dir() / template
    if not path.is_file():
        raise DeckError(f"no template {template} in {inputs_dir()}")
    _split(path.read_text(), template)  # the template's own block must exist
    return _inline(path.read_text().splitlines(), (template,))


def template_parameters(template: str) -> dict[str, str]:
    """The parameters of a template, those of the files it includes among them, and
    their default values."""
    lines = _inlined(template)
    return {name: _VAR.match(lines[i]).group(4) for name, i in _parameter_lines(lines).items()}


def _extensions(template: str, known, values: Mapping[str, object], records, fix_keywords) -> dict:
    """The values of the extension points asked for, checked against the template."""
    words = list(fix_keywords)
    for word in words:
        text = str(word)
        if not text or any(c.isspace() or c in _NOT_IN_KEYWORD for c in text):
            raise DeckError(f"fix keyword {word!r} is empty or holds white space or one of "
                            f"{''.join(sorted(_NOT_IN_KEYWORD))}")
    out = {}
    for arg, value in (("records", None if records is None else str(records)), ("fix_keywords", words or None)):
        if value is None:
            continue
        name = EXTENSION_POINTS[arg]
        if name not in known:
            raise DeckError(f"template {template} declares no extension point {name} (for {arg} = {value!r})")
        if name in values:
            raise DeckError(f"{name} is given twice: as a value and as {arg} = {value!r}")
        out[name] = value
    return out


def render(template: str, values: Mapping[str, object], header: str = "", *, records: str | Path | None = None,
           fix_keywords: Sequence[object] = ()) -> str:
    """Render ``inputs/<template>`` with ``values`` for its parameters.

    The ``include`` lines that name files of ``inputs/`` are inlined, and the
    parameters of those files (their own parameter blocks, e.g. the contacts of
    ``contacts.in``) take values like the template's.

    Parameters
    ----------
    template : str
        File name in ``inputs/``.
    values : mapping
        Parameter values; each key must be a parameter of the template or of a file it
        includes.  A list becomes one quoted word whose items ``${NAME}`` expands to.
    header : str
        Comment text (several lines allowed) put at the top of the deck,
        typically the scene the values were derived from.
    records : str or Path, optional
        Extension point ``extra_records``: a file of LIGGGHTS commands the deck includes
        (at run time, relative to the run directory; the template says where).
    fix_keywords : sequence, optional
        Extension point ``extra_fix_keywords``: words appended to the template's fix line,
        e.g. ``["dz", 1.5, "dzmax", 1.5]``.

    Raises
    ------
    DeckError
        For an unknown parameter, a value that cannot be written, or an extension point
        the template does not declare.

    Examples
    --------
    >>> deck = render("transport.in", {}, fix_keywords=["dz", 1.5])
    >>> 'variable        extra_fix_keywords index "dz 1.5"' in deck
    True
    """
    lines = _inlined(template)
    known = _parameter_lines(lines)
    values = {**values, **_extensions(template, known, values, records, fix_keywords)}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise DeckError(f"template {template} has no parameter {unknown[0]!r} (it has: {', '.join(sorted(known))})")
    for name, value in values.items():
        m = _VAR.match(lines[known[name]])
        lines[known[name]] = f"{m.group(1)}{name}{m.group(3)}{_format(value)}{m.group(5)}"
    top = [f"# {line}".rstrip() for line in header.strip().splitlines()] if header else []
    top.append(f"# Rendered from inputs/{template} by sedtrans; parameters below can be overridden "
               "with -var NAME VALUE.")
    return "\n".join(top + [""] + lines) + "\n"


def write_deck(path: Path, template: str, values: Mapping[str, object], header: str = "", *,
               records: str | Path | None = None, fix_keywords: Sequence[object] = ()) -> Path:
    """Render (:func:`render`) and write a deck (atomically: a partial deck never exists
    under its name)."""
    path = Path(path)
    text = render(template, values, header, records=records, fix_keywords=fix_keywords)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return path
