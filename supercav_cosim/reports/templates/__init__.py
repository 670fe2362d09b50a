"""The markdown reports' templates (``string.Template``): the prose lives in the ``.md`` files of this folder,
the numbers and tables come from the code that computes them (:mod:`..beyond_the_paper`, :mod:`..reproduction`,
:mod:`..campaign_summary`)."""
from __future__ import annotations

from pathlib import Path
from string import Template
from typing import Mapping

FOLDER = Path(__file__).resolve().parent


def placeholders(template: Template) -> set[str]:
    """The names ``$name`` or ``${name}`` of a template (``$$`` is a dollar sign)."""
    return {m.group("named") or m.group("braced") for m in template.pattern.finditer(template.template)
            if m.group("named") or m.group("braced")}


def render_template(name: str, values: Mapping[str, str]) -> str:
    """The template ``name`` of this folder with ``values`` in its placeholders: every placeholder needs a
    value and every value a placeholder (a report that silently drops a table, or shows ``$x``, is wrong)."""
    template = Template((FOLDER / name).read_text(encoding="utf-8"))
    names = placeholders(template)
    if names != set(values):
        raise KeyError(f"templates/{name}: no value for {sorted(names - set(values))}, "
                       f"no placeholder for {sorted(set(values) - names)}")
    return template.substitute(values)


def render_lines(name: str, values: Mapping[str, str]) -> list[str]:
    """:func:`render_template` as lines: the text less its last newline, split at the others (a template
    that is a piece of a report, joined to the rest by newlines)."""
    text = render_template(name, values)
    return (text[:-1] if text.endswith("\n") else text).split("\n")
