"""The reference sections generated from the code (written into the pages, and again at build
time by the MkDocs hooks), and the math.

- A page's block ``<!-- generated: config.schema.json -->`` … ``<!-- end generated -->`` (or
  ``robot.schema.json``) holds one table per section of that schema
  (``workflow/src/waistmodel/schemas/``): every key with its type, default, allowed range and
  description.
- A block ``<!-- generated: cli -->`` … ``<!-- end generated -->`` holds every subcommand of the
  parser the ``waistmodel`` command runs (:func:`waistmodel.cli.build_parser`): its description,
  usage and arguments.
- ``make docs-pages`` (``python docs/hooks.py``) writes the blocks into the pages, so that they
  are readable in the repository too; ``tests/test_generated_docs.py`` fails when a committed
  page is not what the code generates; the site build regenerates them as well.
- Formulas are marked by ``pymdownx.arithmatex`` (generic mode) and turned into MathML here with
  latex2mathml, so that the site shows them with no JavaScript and no network. A formula that
  cannot be converted is a warning, which fails a ``--strict`` build.

The pages therefore cannot drift from the schema or the parser: they are rebuilt from them.
"""

from __future__ import annotations

import argparse
import html
import json
import logging
import os
import re
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Any

log = logging.getLogger("mkdocs.hooks.waistmodel")

SCHEMAS = Path(__file__).resolve().parents[1] / "workflow" / "src" / "waistmodel" / "schemas"
MARKER = re.compile(r"^<!-- generated: (\S+) -->$", re.M)
END = "<!-- end generated -->"
# a block: its marker line, what was generated last time (if anything) and the end line
BLOCK = re.compile(
    r"^<!-- generated: (\S+) -->\n(?:(?:(?!<!-- generated: ).)*?\n<!-- end generated -->$)?",
    re.M | re.S,
)
MATH = re.compile(r'<(span|div) class="arithmatex">(.*?)</\1>', re.S)


# ---------------------------------------------------------------- configuration (JSON schemas)


def _resolve(node: dict, root: dict) -> dict:
    """``node`` with a local ``$ref`` (``#/$defs/...``) merged in; the node's own keys win."""
    while "$ref" in node:
        target: Any = root
        for part in node["$ref"].removeprefix("#/").split("/"):
            target = target[part]
        merged = {**target, **{k: v for k, v in node.items() if k != "$ref"}}
        node = merged
    return node


def _value(value: Any) -> str:
    """A default or bound as the YAML user would write it."""
    if value is None:
        return "`null`"
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, str):
        # an empty string as an empty code box (a Markdown code span cannot be empty)
        return f"`{value}`" if value else '<code title="empty string"></code>'
    return f"`{json.dumps(value)}`"


def _type(node: dict, root: dict) -> str:
    """The type of a key in words: ``number or null``, ``one of rest, reference``, ``4 × [3 ×
    number]``."""
    node = _resolve(node, root)
    if "enum" in node:
        return "one of " + ", ".join(_value(v) for v in node["enum"])
    kinds = node.get("type", "any")
    kinds = kinds if isinstance(kinds, list) else [kinds]
    words = []
    for kind in kinds:
        if kind == "array":
            items = _resolve(node.get("items", {}), root)
            count = node.get("minItems")
            inner = _type(items, root)
            inner = f"[{inner}]" if "×" in inner else inner
            if count is not None and count == node.get("maxItems"):
                words.append(f"{count} × {inner}")
            else:
                words.append(f"list of {inner}")
        elif kind == "object":
            words.append("mapping")
        else:
            words.append(kind)
    return " or ".join(words)


def _range(node: dict, root: dict) -> str:
    """The allowed range of a key: ``> 0``, ``≥ 0 and ≤ 1``, ``each > 0``, ``multiple of 2``."""
    node = _resolve(node, root)
    bounds = [
        (op, node[key])
        for key, op in (
            ("minimum", "≥"),
            ("exclusiveMinimum", ">"),
            ("maximum", "≤"),
            ("exclusiveMaximum", "<"),
        )
        if key in node
    ]
    parts = [" and ".join(f"{op} {json.dumps(v)}" for op, v in bounds)] if bounds else []
    if "multipleOf" in node:
        parts.append(f"multiple of {json.dumps(node['multipleOf'])}")
    if node.get("type") == "array" or "array" in node.get("type", []):
        inner = _range(node.get("items", {}), root)
        if inner and inner != "–":
            parts.append(f"each {inner}")
    return ", ".join(p for p in parts if p) or "–"


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _leaves(node: dict, root: dict, prefix: str) -> list[tuple[str, dict, bool]]:
    """Every key below ``node`` whose value is not itself a mapping of keys, as (dotted path,
    schema, required), in the schema's order; mappings are walked recursively."""
    rows = []
    required = set(node.get("required", []))
    for name, child in node.get("properties", {}).items():
        child = _resolve(child, root)
        path = f"{prefix}{name}"
        if "properties" in child:
            rows.append((path, child, name in required))
            rows += _leaves(child, root, path + ".")
        else:
            rows.append((path, child, name in required))
    return rows


def _table(rows: list[tuple[str, dict, bool]], root: dict) -> str:
    lines = [
        "| key | type | default | allowed | description |",
        "| --- | --- | --- | --- | --- |",
    ]
    for path, node, required in rows:
        if "default" in node:
            default = _value(node["default"])
        else:
            default = "required" if required else "–"
        kind = "mapping" if "properties" in node else _type(node, root)
        lines.append(
            f"| `{path}` | {_cell(kind)} | {_cell(default)} | {_cell(_range(node, root))} "
            f"| {_cell(node.get('description', '–'))} |"
        )
    return "\n".join(lines)


def schema_reference(name: str) -> str:
    """Markdown for every key of the schema ``name``: one table for the top-level values, then one
    section (heading level 3) per top-level mapping, named by its key."""
    root = json.loads((SCHEMAS / name).read_text(encoding="utf-8"))
    plain = []
    sections = []
    for key, child in root.get("properties", {}).items():
        child = _resolve(child, root)
        if "properties" in child:
            rows = _leaves(child, root, f"{key}.")
            intro = child.get("description", f"The keys of the `{key}` section.")
            sections.append(f"### `{key}`\n\n{_cell(intro)}\n\n{_table(rows, root)}\n")
        else:
            plain.append((key, child, key in root.get("required", [])))
    parts = [
        f"Generated from `workflow/src/waistmodel/schemas/{name}` by `make docs-pages` (checked "
        "by the tests, and again when the site is built)."
    ]
    if plain:
        parts.append(_table(plain, root) + "\n")
    return "\n\n".join(parts + sections)


# ---------------------------------------------------------------- command line (argparse)


@contextmanager
def _columns(width: int):
    """argparse wraps usage lines to the terminal's width: make it fixed while we format."""
    before = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(width)
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = before


def subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The subcommands of ``parser`` by name, in the order they were added."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _arguments_table(parser: argparse.ArgumentParser) -> str:
    lines = ["| argument | value | default | description |", "| --- | --- | --- | --- |"]
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction | argparse._SubParsersAction):
            continue
        if action.option_strings:
            name = ", ".join(f"`{s}`" for s in action.option_strings)
        else:
            name = f"`{action.metavar or action.dest}`"
        if action.nargs == 0:
            value = "–"
        else:
            metavar = action.metavar or (action.dest.upper() if action.option_strings else "")
            metavar = " ".join(metavar) if isinstance(metavar, tuple) else metavar
            value = f"`{metavar}`" if metavar else "–"
            if action.nargs in ("+", "*"):
                value += " …"
        if action.required or (not action.option_strings and action.nargs not in ("?", "*")):
            default = "required"
        elif action.default in (None, False, argparse.SUPPRESS) or action.nargs == 0:
            default = "–"
        else:
            default = _value(action.default)
        extra = " (repeatable)" if isinstance(action, argparse._AppendAction) else ""
        lines.append(
            f"| {name} | {_cell(value)} | {default} | {_cell((action.help or '') + extra)} |"
        )
    return "\n".join(lines)


def cli_reference() -> str:
    """Markdown for the ``waistmodel`` command: the top-level options, then one section per
    subcommand with its description, usage and arguments."""
    from waistmodel.cli import build_parser

    parser = build_parser()
    with _columns(90):
        parts = [
            "Generated from the command's argument parser (`waistmodel.cli.build_parser`) by "
            "`make docs-pages` (checked by the tests, and again when the site is built); "
            "`waistmodel COMMAND --help` prints the same.",
            "| command | what it does |\n| --- | --- |\n"
            + "\n".join(
                f"| [`{name}`](#{name}) | {_cell(sub.description or '')} |"
                for name, sub in subcommands(parser).items()
            ),
        ]
        for name, sub in subcommands(parser).items():
            lines = sub.format_usage().removeprefix("usage: ").rstrip().splitlines()
            indent = " " * len("usage: ")  # argparse indents continuation lines past "usage: "
            usage = "\n".join([lines[0]] + [line.removeprefix(indent) for line in lines[1:]])
            parts.append(
                f"### `{name}` {{#{name}}}\n\n{sub.description or ''}\n\n"
                f"```text\n{usage}\n```\n\n{_arguments_table(sub)}\n"
            )
    return "\n\n".join(parts)


GENERATORS = {
    "config.schema.json": lambda: schema_reference("config.schema.json"),
    "robot.schema.json": lambda: schema_reference("robot.schema.json"),
    "cli": cli_reference,
}


# ---------------------------------------------------------------- the pages and the hooks


def render(markdown: str, where: str = "") -> str:
    """``markdown`` with each generated block (its ``<!-- generated: NAME -->`` line, then up to
    ``<!-- end generated -->``) holding what its generator writes now."""

    def generate(match: re.Match) -> str:
        name = match.group(1)
        if name not in GENERATORS:
            log.warning("%s: unknown generated section %r", where, name)
            return match.group(0)
        return f"<!-- generated: {name} -->\n{GENERATORS[name]().rstrip()}\n{END}"

    return BLOCK.sub(generate, markdown)


def write_pages(docs_dir: str | os.PathLike) -> list[Path]:
    """Bring every page of ``docs_dir`` with a generated block up to date; return the pages
    that changed."""
    changed = []
    for page in sorted(Path(docs_dir).glob("*.md")):
        text = page.read_text(encoding="utf-8")
        if MARKER.search(text) and (fresh := render(text, page.name)) != text:
            page.write_text(fresh, encoding="utf-8")
            changed.append(page)
    return changed


def on_page_markdown(markdown: str, page, config, files) -> str:
    """The page with its generated blocks regenerated (the site is current even when a
    committed page is not)."""
    return render(markdown, page.file.src_uri)


def on_page_content(content: str, page, config, files) -> str:
    """Formulas (arithmatex's generic output) -> MathML."""
    from latex2mathml.converter import convert

    def to_mathml(match: re.Match) -> str:
        tag, text = match.group(1), html.unescape(match.group(2)).strip()
        display = "block" if tag == "div" else "inline"
        tex = text[2:-2] if text[:2] in ("\\(", "\\[") else text
        try:
            mathml = convert(tex.strip(), display=display)
        except Exception as exc:
            log.warning("%s: formula %r cannot be shown (%s)", page.file.src_uri, tex, exc)
            return match.group(0)
        if "\\" in mathml:  # latex2mathml keeps a command it does not know as text
            log.warning("%s: formula %r has a command MathML cannot show", page.file.src_uri, tex)
        return f'<{tag} class="arithmatex">{mathml}</{tag}>'

    return MATH.sub(to_mathml, content)


if __name__ == "__main__":  # make docs-pages
    for changed_page in write_pages(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).parent):
        print(f"wrote {changed_page}")
