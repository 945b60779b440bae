"""The documentation site: it builds strictly and offline, its generated pages follow the schemas
and the parser, and its pages show in a browser with nothing fetched from outside the site."""

from __future__ import annotations

import argparse
import html
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from headless import chromium, needs_chromium
from waistmodel.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
SCHEMAS = ROOT / "workflow" / "src" / "waistmodel" / "schemas"
README_LINES_MAX = 120


def _build(config: Path, site: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    command = [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(config)]
    command += ["-d", str(site)]
    return subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    built = _build(ROOT / "mkdocs.yml", out)
    assert built.returncode == 0, built.stderr[-3000:]
    return out


def _text(fragment: str) -> str:
    """The visible text of an HTML fragment, whitespace collapsed."""
    return " ".join(html.unescape(re.sub(r"<[^>]+>", " ", fragment)).split())


def _section(page: str, heading_id: str) -> str:
    """The HTML of a page from the heading with ``heading_id`` to the next heading of its level."""
    start = re.search(rf'<h([1-6]) id="{re.escape(heading_id)}"', page)
    assert start, f"no heading #{heading_id}"
    end = re.compile(rf"<h[1-{start.group(1)}][ >]").search(page, start.end())
    return page[start.start() : end.start() if end else len(page)]


def _rows(fragment: str) -> dict[str, list[str]]:
    """Table rows by the text of their first cell: the cells' texts."""
    rows = {}
    for row in re.findall(r"<tr>(.*?)</tr>", fragment, re.S):
        cells = [_text(c) for c in re.findall(r"<td[^>]*>(.*?)</td>", row, re.S)]
        if cells:
            rows[cells[0]] = cells
    return rows


# ---------------------------------------------------------------- building


def test_every_page_of_the_nav_is_built(site):
    config = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    pages = re.findall(r"^  - [^:]+: (\S+\.md)$", config, re.M)
    assert len(pages) == 12
    for page in pages:
        assert (ROOT / "docs" / page).is_file(), page
        assert (site / page.replace(".md", ".html")).is_file(), page


@pytest.mark.parametrize(
    ("change", "warning"),
    [
        ("orphan", "not included in the"),
        ("broken link", "nowhere.md"),
        ("missing anchor", "#no-such-heading"),
        ("unknown formula command", "MathML cannot show"),
    ],
)
def test_the_strict_build_fails_on(change, warning, tmp_path):
    """A copy of the site with one fault: the build must fail and say why."""
    shutil.copy2(ROOT / "mkdocs.yml", tmp_path / "mkdocs.yml")
    shutil.copytree(ROOT / "docs", tmp_path / "docs")
    (tmp_path / "workflow").symlink_to(ROOT / "workflow")  # the schemas the hooks read
    docs = tmp_path / "docs"
    if change == "orphan":
        (docs / "orphan.md").write_text("# Orphan\n\nIn no nav.\n", encoding="utf-8")
    else:
        extra = {
            "broken link": "[a page](nowhere.md)",
            "missing anchor": "[a heading](method.md#no-such-heading)",
            "unknown formula command": "$\\notacommand{x}$",
        }[change]
        with (docs / "outputs.md").open("a", encoding="utf-8") as page:
            page.write(f"\n{extra}\n")
    built = _build(tmp_path / "mkdocs.yml", tmp_path / "site")
    assert built.returncode != 0
    assert warning in built.stderr


def test_the_site_fetches_nothing_from_elsewhere(site):
    """No page loads a script, style sheet, font or image from another host."""
    for page in site.glob("*.html"):
        text = page.read_text(encoding="utf-8")
        loads = re.findall(r'<(?:script|link|img)\b[^>]*?(?:src|href)="([^"]+)"', text)
        remote = [u for u in loads if re.match(r"(https?:)?//", u)]
        assert remote == [], (page.name, remote)


# ---------------------------------------------------------------- generated pages


def _resolve(node: dict, root: dict) -> dict:
    while "$ref" in node:
        target = root
        for part in node["$ref"].removeprefix("#/").split("/"):
            target = target[part]
        node = {**target, **{k: v for k, v in node.items() if k != "$ref"}}
    return node


def _schema_keys(node: dict, root: dict, prefix: str = "") -> dict[str, dict]:
    """Every key of a schema, nested mappings walked, as dotted path -> its schema."""
    keys = {}
    for name, child in _resolve(node, root).get("properties", {}).items():
        child = _resolve(child, root)
        keys[prefix + name] = child
        keys |= _schema_keys(child, root, f"{prefix}{name}.")
    return keys


@pytest.mark.parametrize(
    ("schema", "heading"),
    [("config.schema.json", "configconfigyaml"), ("robot.schema.json", "configrobotyaml")],
)
def test_the_configuration_page_lists_every_key_of_the_schema(site, schema, heading):
    root = json.loads((SCHEMAS / schema).read_text(encoding="utf-8"))
    keys = _schema_keys(root, root)
    assert len(keys) > 10
    page = (site / "configuration.html").read_text(encoding="utf-8")
    rows = _rows(_section(page, heading))
    for path, node in keys.items():
        if "properties" in node and "." not in path:  # a section: a heading, then its keys
            assert f'id="{path}"' in page, f"{schema}: no section for {path}"
            continue
        assert path in rows, f"{schema}: {path} is not on the Configuration page"
        _, kind, default, allowed, description = rows[path]
        assert description not in ("", "–"), f"{path} has no description"
        assert description == " ".join(node["description"].split())
        if "default" in node:
            value = node["default"]
            assert default == (value if isinstance(value, str) else json.dumps(value)), path
        else:
            assert default in ("required", "–"), path
        for bound in ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"):
            if bound in node:
                assert json.dumps(node[bound]) in allowed, (path, bound)
        if "enum" in node:
            assert all(str(v) in kind for v in node["enum"]), path


def test_the_cli_page_lists_every_subcommand_and_its_options(site):
    parser = build_parser()
    (commands,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert len(commands.choices) >= 12
    page = (site / "cli.html").read_text(encoding="utf-8")
    for name, sub in commands.choices.items():
        section = _section(page, name)
        assert (sub.description or "") in _text(section), name
        rows = _rows(section)
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            label = ", ".join(action.option_strings) or action.metavar or action.dest
            assert label in rows, f"{name}: {label} is not on the CLI page"
            if action.required:
                assert rows[label][2] == "required", (name, label)


def test_every_test_the_troubleshooting_page_names_exists():
    page = (ROOT / "docs" / "troubleshooting.md").read_text(encoding="utf-8")
    named = set(re.findall(r"\b(test_\w+)\b", page)) - {"test_bad_input", "test_fuzz_readers"}
    named -= {Path(p).stem for p in re.findall(r"tests/(\w+\.py)", page)}
    assert len(named) > 30
    defined = set()
    for module in (ROOT / "tests").glob("test_*.py"):
        defined |= set(re.findall(r"^def (test_\w+)", module.read_text(encoding="utf-8"), re.M))
    assert sorted(named - defined) == []


# ---------------------------------------------------------------- the README


def test_the_readme_is_short_and_its_links_resolve():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= README_LINES_MAX
    assert text.startswith("# waistmodel\n\n```sh\nmake run ")
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    assert any(link.startswith("docs/") for link in links)
    for link in links:
        assert not re.match(r"[a-z]+:", link), link  # relative, so they work on any host
        assert (ROOT / link).exists(), link
    assert "shared" not in text


# ---------------------------------------------------------------- in a browser


def _open(browser, page: Path) -> tuple:
    """Open a built page from disk; every request outside the site is refused and recorded."""
    view = browser.new_page(viewport={"width": 1280, "height": 900})
    errors: list[str] = []
    outside: list[str] = []
    view.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    view.on("pageerror", lambda e: errors.append(str(e)))

    def route(request_route):
        url = request_route.request.url
        if url.startswith(("file://", "data:", "blob:")):
            request_route.continue_()
        else:
            outside.append(url)
            request_route.abort()

    view.route("**/*", route)
    view.goto(page.as_uri())
    view.wait_for_load_state("load")
    return view, errors, outside


def _colours(shot: Path) -> tuple[int, float]:
    """Distinct colours of a screenshot and the share of its commonest one."""
    from PIL import Image

    with Image.open(shot) as image:
        counts = image.convert("RGB").getcolors(maxcolors=1 << 24)
    total = sum(n for n, _ in counts)
    return len(counts), max(n for n, _ in counts) / total


@needs_chromium
@pytest.mark.parametrize(
    ("page", "title", "h1", "headings", "tables"),
    [
        ("index.html", "waistmodel", "Getting started", ["The two commands", "Where to look"], 0),
        (
            "troubleshooting.html",
            "Troubleshooting - waistmodel",
            "Troubleshooting",
            ["Reading a file", "The recording"],
            6,
        ),
    ],
)
def test_pages_show_in_headless_chromium(site, page, title, h1, headings, tables, tmp_path):
    shot = tmp_path / page.replace(".html", ".png")
    with chromium() as browser:
        view, errors, outside = _open(browser, site / page)
        page_title = view.title()
        heading = view.locator("article h1")
        h1_text, h1_visible = heading.inner_text(), heading.is_visible()
        visible = {h: view.get_by_role("heading", name=h).first.is_visible() for h in headings}
        table_count = view.locator("article table").count()
        images = view.eval_on_selector_all(
            "article img", "els => els.map(e => [e.complete, e.naturalWidth])"
        )
        nav = view.locator("nav.md-nav--primary").first.inner_text()
        view.screenshot(path=str(shot), full_page=True)
    assert outside == []
    assert errors == []
    assert page_title == title
    assert h1_visible and h1_text.removesuffix("¶") == h1  # ¶: the permalink
    assert all(visible.values()), visible
    assert table_count >= tables
    assert all(done and width > 100 for done, width in images), images
    assert "Troubleshooting" in nav and "Configuration" in nav
    distinct, commonest = _colours(shot)
    assert distinct > 50 and commonest < 0.95, (distinct, commonest)


@needs_chromium
def test_formulas_are_laid_out_as_mathml(site):
    with chromium() as browser:
        view, errors, outside = _open(browser, site / "method.html")
        sizes = view.eval_on_selector_all(
            "article .arithmatex math",
            "els => els.map(e => e.getBoundingClientRect()).map(r => [r.width, r.height])",
        )
        raw_tex = view.locator("article").inner_text().count("\\frac")
    assert outside == [] and errors == []
    assert len(sizes) > 50
    assert all(w > 0 and h > 0 for w, h in sizes)
    assert raw_tex == 0
