"""The report's two pages, index.html and report.md, rendered by jinja2 from one context
(:func:`grainshear.report.context.build_context`): both say the same things in the same order.

The templates are package data (``grainshear/report/templates/*.j2``): ``index.html.j2`` (HTML-escaped) and
``report.md.j2`` (Markdown, its table cells escaped by the ``md_cell`` filter). Paths to figures and
tables are relative, so the report directory can be moved or committed as it is.
"""

from __future__ import annotations

import functools

import jinja2


def md_cell(s) -> str:
    """A Markdown table cell: ``|`` escaped, newlines flattened."""
    return str(s).replace("|", "\\|").replace("\n", " ")


@functools.cache
def environment() -> jinja2.Environment:
    """The jinja2 environment of the report templates (HTML autoescaped, Markdown not)."""
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("grainshear.report", "templates"),
        autoescape=lambda name: name is not None and name.endswith(".html.j2"),
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        undefined=jinja2.StrictUndefined,
    )
    env.filters["md_cell"] = md_cell
    return env


def render(template: str, ctx: dict) -> str:
    """Render the template ``template`` (a file name under templates/) with the context ``ctx``."""
    return environment().get_template(template).render(**ctx)


def render_markdown(ctx: dict) -> str:
    """report.md from a context of :func:`~grainshear.report.context.build_context`."""
    return render("report.md.j2", ctx)


def render_html(ctx: dict) -> str:
    """index.html from a context of :func:`~grainshear.report.context.build_context`."""
    return render("index.html.j2", ctx)


__all__ = ["environment", "md_cell", "render", "render_html", "render_markdown"]
