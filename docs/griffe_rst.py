"""A griffe extension for the API pages: granflow's docstrings are numpy-style with a few
reStructuredText habits (``:class:`X```, ``::`` literal blocks, bare ``>>>`` doctests);
this turns those into Markdown before mkdocstrings renders them. Docstrings in the source
stay as they are (the doctests run from them).
"""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import griffe

_here = Path(__file__).resolve().parent
if "gen_reference" not in sys.modules:
    _spec = importlib.util.spec_from_file_location("gen_reference", _here / "gen_reference.py")
    _mod = importlib.util.module_from_spec(_spec)
    sys.modules["gen_reference"] = _mod
    _spec.loader.exec_module(_mod)
clean_rst = sys.modules["gen_reference"].clean_rst

_SECTION = re.compile(
    r"^(Examples|Parameters|Returns|Raises|Attributes|Notes|Yields|Warns|"
    r"Other Parameters|See Also|References)\s*$"
)


def fence_doctests(text: str) -> str:
    """Wrap runs of ``>>>`` lines (with their output, up to a blank line) in ```pycon
    fences. Inside a numpy "Examples" section griffe parses them itself; after another
    numpy section (a doctest below "Parameters") they get an "Examples" heading of their
    own, which griffe then parses. ("Example", singular, is an admonition to griffe: its
    doctests are fenced.)"""
    lines = text.split("\n")
    out: list[str] = []
    section = ""
    i = 0
    while i < len(lines):
        line = lines[i]
        if (
            _SECTION.match(line.strip())
            and i + 1 < len(lines)
            and set(lines[i + 1].strip()) == {"-"}
        ):
            section = line.strip()
        if line.lstrip().startswith(">>>") and section and section != "Examples":
            if out and out[-1].strip():
                out.append("")
            out += ["Examples", "--------"]
            section = "Examples"
        if line.lstrip().startswith(">>>") and not section:
            indent = line[: len(line) - len(line.lstrip())]
            block = []
            while i < len(lines) and lines[i].strip():
                block.append(lines[i][len(indent) :] if lines[i].startswith(indent) else lines[i])
                i += 1
            if out and out[-1].strip():
                out.append("")
            out += [indent + "```pycon", *[indent + b for b in block], indent + "```"]
            continue
        out.append(line)
        i += 1
    return "\n".join(out)


_TAG = re.compile(r"<(?=[A-Za-z/!?])")


def escape_angle_brackets(text: str) -> str:
    """``<u>`` in a docstring is a mean, not an HTML tag: escape every ``<`` that would
    open a tag, except in code (backtick spans, fences, doctest lines and the literal block
    after a ``::``)."""
    out: list[str] = []
    fence = literal = False
    literal_indent = 0
    for line in text.split("\n"):
        s = line.strip()
        indent = len(line) - len(line.lstrip())
        if s.startswith("```"):
            fence = not fence
            out.append(line)
            continue
        if fence or s.startswith((">>>", "...")):
            out.append(line)
            continue
        if literal:
            if not s or indent > literal_indent:
                out.append(line)
                continue
            literal = False
        if line.rstrip().endswith("::"):
            literal, literal_indent = True, indent
        parts = re.split(r"(`+[^`]*`+)", line)
        out.append("".join(p if p.startswith("`") else _TAG.sub("&lt;", p) for p in parts))
    return "\n".join(out)


def _fix(obj) -> None:
    if obj.docstring is not None:
        text = escape_angle_brackets(obj.docstring.value)
        obj.docstring.value = fence_doctests(clean_rst(text))
    for member in obj.members.values():
        if not member.is_alias:
            _fix(member)


class RstToMarkdown(griffe.Extension):
    """Rewrite every docstring of a loaded package (see the module docstring)."""

    def on_package(self, *, pkg, **kwargs) -> None:
        _fix(pkg)
