"""mkdocs hooks: config tables generated from the recipes' YAML, source included by name.

Two placeholders, replaced in every page's markdown before it is rendered:

- ``<!-- config-table: recipes/x.yaml [base=recipes/y.yaml] -->``: one row per config field
  of ``recipes/x.yaml`` (its dotted name, its default, the comment that documents it where it
  is declared). A field the file sets without a comment takes its documentation from the
  file it inherits from (a Hydra ``defaults`` entry naming a sibling YAML, or ``base=``).
  Hydra's own ``hydra:`` settings are left out.
- ``<!-- source: path/to/file.py:Name.attr -->``: the source of that function, class or
  assignment (its docstring left to the API reference), as a fenced code block, found with
  :mod:`ast` by name (no line numbers to drift).

A third hook turns the Sphinx roles left in rendered docstrings into cross-references.

Nothing is pasted: the tables and code always show what the files say. A missing file, field
doc or name fails the build (``tests/test_docs_site.py`` builds it ``--strict``).
"""

from __future__ import annotations

import ast
import html
import re
import textwrap
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent
CONFIG_TABLE = re.compile(r"<!-- config-table: (?P<path>\S+)(?: base=(?P<base>\S+))? -->")
SOURCE = re.compile(r"<!-- source: (?P<path>[^:\s]+):(?P<name>[\w.]+) -->")
# a Sphinx role left in a docstring, as mkdocstrings renders it: :class:<code>~a.b.C</code>
LITERAL_MARKER = re.compile(r"::(?=(?:</p>)?\s*<div class=\"(?:language-|highlight))")
ROLE = re.compile(
    r":(?:class|func|meth|mod|attr|data|exc|obj):<code>(?P<tilde>~?)(?P<id>[\w.]+)</code>"
)
KEY_LINE = re.compile(r"^(?P<indent> *)(?P<item>- )?(?P<key>[\w-]+):(?P<rest>.*)$")
LIST_ITEM = re.compile(r"^(?P<indent> *)- (?P<rest>.*)$")


@dataclass
class Field:
    """One config field: dotted name, default (as written) and its documentation."""

    name: str
    default: str
    doc: str
    indent: int


def _split_comment(text: str) -> tuple[str, str]:
    value, _, comment = text.partition(" #")
    if value.lstrip().startswith("#"):  # no value, only a comment
        return "", value.lstrip()[1:].strip()
    return value.strip(), comment.strip()


def config_fields(path: Path) -> list[Field]:
    """The fields of a recipe YAML with the comments beside them, in file order.

    A comment-only line indented past the field above continues that field's doc; a list
    under a key (``train_weights:`` then ``- [1.0, 1.0]  # forwards``) is that key's default.
    """
    fields: list[Field] = []
    parents: list[tuple[int, str]] = []  # (indent, name) of the mappings we are inside
    for raw in path.read_text().splitlines():
        if not raw.strip():
            continue
        stripped = raw.lstrip()
        indent = len(raw) - len(stripped)
        if stripped.startswith("#"):
            if fields and indent > fields[-1].indent:
                fields[-1].doc = f"{fields[-1].doc} {stripped[1:].strip()}".strip()
            continue
        key = KEY_LINE.match(raw)
        item = LIST_ITEM.match(raw)
        if key and not key.group("item"):
            while parents and parents[-1][0] >= indent:
                parents.pop()
            name = ".".join([*(p for _, p in parents), key.group("key")])
            value, doc = _split_comment(key.group("rest"))
            fields.append(Field(name, value, doc, indent))
            if not value:
                parents.append((indent, key.group("key")))
        elif item and fields:
            value, doc = _split_comment(item.group("rest"))
            owner = fields[-1]
            owner.default = f"{owner.default}, {value}" if owner.default else value
            if doc:
                owner.doc = f"{owner.doc} `{value}`: {doc}.".strip()
    return fields


def _defaults_bases(path: Path, fields: list[Field]) -> list[Path]:
    """The sibling YAML files a Hydra ``defaults`` list inherits from."""
    bases = []
    for field in fields:
        if field.name == "defaults":
            for entry in (e.strip() for e in field.default.split(",")):
                candidate = path.with_name(f"{entry}.yaml")
                if candidate.is_file():
                    bases.append(candidate)
    return bases


def documented_fields(path: Path, base: Path | None = None) -> list[Field]:
    """Leaf fields (sections too, where they carry a comment) with docs, inherited if need be.

    ``defaults`` and ``hydra.*`` are left out; a field without any doc keeps ``doc=""``
    (``tests/test_docs_site.py`` asserts there is none).
    """
    fields = config_fields(path)
    bases = _defaults_bases(path, fields) + ([base] if base is not None else [])
    inherited: dict[str, str] = {}
    for parent in bases:
        for field in documented_fields(parent):
            inherited.setdefault(field.name, field.doc)
    sections = {f.name.rsplit(".", 1)[0] for f in fields if "." in f.name}
    kept = []
    for field in fields:
        if field.name == "defaults" or field.name.split(".")[0] == "hydra":
            continue
        if field.name in sections and not field.default:
            if not field.doc:
                continue  # a plain section heading: its leaves carry the docs
        elif not field.doc and field.name in inherited:
            field.doc = f"as in the file it extends: {inherited[field.name]}"
        kept.append(field)
    return kept


def _cell(text: str) -> str:
    """``text`` safe in a table cell: code spans kept, markup outside them escaped."""
    parts = text.split("`")
    for i, part in enumerate(parts):
        if i % 2 == 0:  # outside a code span
            part = html.escape(part, quote=False).replace("*", "\\*").replace("_", "\\_")
        parts[i] = part.replace("|", "\\|")
    return "`".join(parts)


def config_table(path: str, base: str | None = None) -> str:
    """The markdown table of ``path``'s fields (repository-relative paths)."""
    fields = documented_fields(ROOT / path, ROOT / base if base else None)
    missing = [f.name for f in fields if not f.doc]
    if missing:
        raise ValueError(f"{path}: config fields without a comment: {missing}")
    rows = ["| field | default | what it does |", "|---|---|---|"]
    for f in fields:
        default = f"`{f.default}`".replace("|", "\\|") if f.default else ""
        rows.append(f"| `{f.name}` | {default} | {_cell(f.doc)} |")
    return "\n".join(rows)


def source_of(path: str, name: str) -> str:
    """The source lines of ``name`` (``Class``, ``function``, ``Class.method``, ``CONSTANT``)."""
    file = ROOT / path
    text = file.read_text()
    body: list[ast.stmt] = ast.parse(text).body
    node: ast.AST | None = None
    for part in name.split("."):
        node = next((n for n in body if _names(n) and part in _names(n)), None)
        if node is None:
            raise ValueError(f"{path} has no {name!r}")
        body = getattr(node, "body", [])
    start = min([node.lineno, *(d.lineno for d in getattr(node, "decorator_list", []))])
    lines = text.splitlines()[start - 1 : node.end_lineno]
    doc = getattr(node, "body", [None])[0]
    if isinstance(doc, ast.Expr) and isinstance(doc.value, ast.Constant):
        if isinstance(doc.value.value, str):  # the docstring: the API reference shows it
            del lines[doc.lineno - start : doc.end_lineno - start + 1]
    return textwrap.dedent("\n".join(lines))


def _names(node: ast.AST) -> set[str]:
    if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
        return {node.name}
    if isinstance(node, ast.Assign):
        return {t.id for t in node.targets if isinstance(t, ast.Name)}
    if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
        return {node.target.id}
    return set()


def render(markdown: str) -> str:
    """``markdown`` with every placeholder replaced."""
    markdown = CONFIG_TABLE.sub(lambda m: config_table(m["path"], m["base"]), markdown)
    return SOURCE.sub(
        lambda m: (
            f'```python title="{m["path"]}: {m["name"]}"\n{source_of(m["path"], m["name"])}\n```'
        ),
        markdown,
    )


def cross_references(html_text: str) -> str:
    """Sphinx roles in rendered docstrings (``:class:`~a.b.C```) as mkdocs-autorefs references.

    The docstrings keep the roles (``help()`` and IDEs show them as they are); on the site each
    becomes a link to the object's API entry where there is one, plain code otherwise.
    """

    def link(match: re.Match) -> str:
        identifier = match["id"]
        title = identifier.rsplit(".", 1)[-1] if match["tilde"] else identifier
        return f'<autoref identifier="{identifier}" optional><code>{title}</code></autoref>'

    html_text = ROLE.sub(link, html_text)
    return LITERAL_MARKER.sub(":", html_text)  # "text::" before a code block reads "text:"


PLACEHOLDER_TAG = re.compile(r"<(?P<name>[a-z][\w-]*)>")
HTML_TAGS = {"br", "code", "details", "div", "em", "kbd", "p", "span", "strong", "sub", "sup"}


def escape_placeholders(markdown: str) -> str:
    """``<tmp>``-style placeholders outside code as text, not as unknown HTML tags.

    The generated result pages write paths such as ``<tmp>/run/...`` in table cells; a browser
    would swallow the ``<tmp>`` as a tag. Code spans and fenced blocks are left alone.
    """
    lines, fenced = [], False
    for line in markdown.split("\n"):
        if line.lstrip().startswith("```"):
            fenced = not fenced
        elif not fenced:
            parts = line.split("`")
            for i in range(0, len(parts), 2):  # outside code spans
                parts[i] = PLACEHOLDER_TAG.sub(
                    lambda m: m[0] if m["name"] in HTML_TAGS else f"&lt;{m['name']}&gt;", parts[i]
                )
            line = "`".join(parts)
        lines.append(line)
    return "\n".join(lines)


def on_page_markdown(markdown: str, *, page, **kwargs) -> str:
    """mkdocs hook: fill in the placeholders of each page (results pages: escape ``<tmp>``)."""
    if page.file.src_uri.startswith("results/"):
        markdown = escape_placeholders(markdown)
    return render(markdown)


def on_page_content(html_text: str, **kwargs) -> str:
    """mkdocs hook: Sphinx roles of the rendered docstrings as cross-references."""
    return cross_references(html_text)
