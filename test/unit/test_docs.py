"""The documents are self-contained: a clone of the repository has everything they link to.

- every relative link in README.md and docs/*.md resolves to a file (or directory) inside the
  repository, and a link to a heading of a Markdown file finds that heading;
- no file of README.md, docs/, skid_monitor/, config/ or launch/ points outside the repository to the
  team's shared folder;
- the repository paths and ``skid_monitor.*`` names the documents quote in backticks exist;
- the parameter table of docs/INTERFACE.md is the one tools/param_table.py generates from the code;
- a docstring's ``docs/NAME.md, "Heading"`` names a heading that exists.
"""

from __future__ import annotations

import importlib
import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])
SCANNED = ("README.md", "docs", "skid_monitor", "config", "launch", "package.xml", "setup.py", "setup.cfg")
OUTSIDE = re.compile(r"\.\./shared|\bshared/(docs|seed|data)\b")
TEXT_SUFFIXES = {".md", ".py", ".yaml", ".yml", ".xml", ".cfg", ".txt", ".toml", ".json", ".dbc", ""}

FENCE = re.compile(r"^(```|~~~).*?^\1", re.S | re.M)
INLINE_CODE = re.compile(r"`[^`\n]*`")
INLINE_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
REF_LINK = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$", re.M)
HTML_LINK = re.compile(r"""<(?:a|img)\s[^>]*(?:href|src)=["']([^"']+)["']""", re.I)
HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$", re.M)
REPO_PATH = re.compile(r"`((?:skid_monitor|test|tools|benchmarks|config|launch|docs|resource)/[^`\s]*)`")
MODULE_NAME = re.compile(r"`(skid_monitor(?:\.\w+)+)")


def _prose(text: str) -> str:
    """Markdown without code blocks and code spans: links there are examples, not links."""
    return INLINE_CODE.sub("", FENCE.sub("", text))


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"<[^>]+>", "", heading).replace("`", "").strip().lower()
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = FENCE.sub("", path.read_text(encoding="utf-8"))
    seen: dict[str, int] = {}
    out = set()
    for h in HEADING.findall(text):
        s = _slug(h)
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.add(s if n == 0 else f"{s}-{n}")
    return out


def _links(path: Path) -> list[str]:
    text = _prose(path.read_text(encoding="utf-8"))
    return INLINE_LINK.findall(text) + REF_LINK.findall(text) + HTML_LINK.findall(text)


def _is_external(target: str) -> bool:
    return bool(re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I)) or target.startswith("//")


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve_inside_the_repository(doc: Path) -> None:
    problems = []
    for target in _links(doc):
        if _is_external(target):
            continue
        file_part, _, anchor = target.partition("#")
        dest = (doc.parent / file_part).resolve() if file_part else doc
        if not dest.is_relative_to(ROOT):
            problems.append(f"{target}: outside the repository")
            continue
        if not dest.exists():
            problems.append(f"{target}: no such file")
            continue
        if anchor and dest.suffix == ".md" and anchor.lower() not in _anchors(dest):
            problems.append(f"{target}: no heading #{anchor} in {dest.relative_to(ROOT)}")
    assert not problems, f"{doc.relative_to(ROOT)}: " + "; ".join(problems)


def _scanned_files() -> list[Path]:
    files = []
    for name in SCANNED:
        p = ROOT / name
        if p.is_file():
            files.append(p)
        elif p.is_dir():
            files.extend(f for f in sorted(p.rglob("*")) if f.is_file() and f.suffix in TEXT_SUFFIXES
                         and "__pycache__" not in f.parts)
    return files


def test_nothing_points_to_the_shared_folder() -> None:
    """Users get the repository alone: no document, module or shipped file refers them elsewhere."""
    hits = []
    for f in _scanned_files():
        try:
            text = f.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for i, line in enumerate(text.splitlines(), 1):
            if OUTSIDE.search(line):
                hits.append(f"{f.relative_to(ROOT)}:{i}: {line.strip()[:100]}")
    assert not hits, "points outside the repository:\n" + "\n".join(hits)


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_quoted_repository_paths_exist(doc: Path) -> None:
    """A path in backticks (``skid_monitor/core/params.py``, ``test/unit/``) names a real file."""
    missing = []
    for raw in REPO_PATH.findall(doc.read_text(encoding="utf-8")):
        path = raw.split("::")[0].rstrip(".,;:)")
        if any(c in path for c in "*?<>{}[]|…"):
            continue  # a pattern or a placeholder, not one file
        if not (ROOT / path).exists():
            missing.append(raw)
    assert not missing, f"{doc.relative_to(ROOT)} names paths that do not exist: {sorted(set(missing))}"


def _resolves(name: str) -> bool:
    """``name`` is a module of the package, or an attribute of one."""
    parts = name.split(".")
    for i in range(len(parts), 1, -1):
        module = ".".join(parts[:i])
        try:
            found = importlib.util.find_spec(module) is not None
        except ModuleNotFoundError:
            found = False
        if not found:
            continue
        if i == len(parts):
            return True
        try:
            obj = importlib.import_module(module)
        except ImportError as exc:  # every dependency is a test dependency: a broken import fails
            pytest.fail(f"`{name}`: importing {module} fails: {exc}")
        for attr in parts[i:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_quoted_module_names_exist(doc: Path) -> None:
    """``skid_monitor.x.y`` in backticks is a module of the package or a name in one."""
    names = sorted(set(MODULE_NAME.findall(doc.read_text(encoding="utf-8"))))
    missing = [n for n in names if not _resolves(n)]
    assert not missing, f"{doc.relative_to(ROOT)} names modules or objects that do not exist: {missing}"


def test_parameter_table_is_generated_from_the_code() -> None:
    spec = importlib.util.spec_from_file_location("param_table", ROOT / "tools" / "param_table.py")
    assert spec is not None and spec.loader is not None
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    doc = (ROOT / "docs" / "INTERFACE.md").read_text(encoding="utf-8")
    in_doc = tool.table_in_doc(doc)
    assert in_doc is not None, "docs/INTERFACE.md has lost its param-table markers"
    assert in_doc == tool.table(), "docs/INTERFACE.md: table out of date (python tools/param_table.py --write)"


def test_every_parameter_is_in_the_table() -> None:
    from skid_monitor.core.params import PARAMS

    doc = (ROOT / "docs" / "INTERFACE.md").read_text(encoding="utf-8")
    absent = [p.name for p in PARAMS if f"| `{p.name}` |" not in doc]
    assert not absent, f"parameters missing from docs/INTERFACE.md: {absent}"


CITED_SECTION = re.compile(r"docs/(\w+\.md),? [\"“]([^\"”]+)[\"”]")


def test_cited_documents_and_sections_exist() -> None:
    """``docs/NAME.md, "Heading"`` in the package's docstrings and in README.md names a real heading."""
    missing = []
    for f in [ROOT / "README.md", *sorted((ROOT / "skid_monitor").rglob("*.py"))]:
        for name, heading in CITED_SECTION.findall(f.read_text(encoding="utf-8")):
            doc = ROOT / "docs" / name
            if not doc.is_file():
                missing.append(f"{f.relative_to(ROOT)}: docs/{name}")
            elif _slug(heading) not in _anchors(doc):
                missing.append(f'{f.relative_to(ROOT)}: docs/{name}, "{heading}"')
    assert not missing, "cited documents or sections that do not exist: " + "; ".join(missing)


# ---------------------------------------------------------------- README for users; generated results

README_MAX_LINES = 300
LOG_PATTERNS = {
    "a date": re.compile(r"\b(?:19|20)\d\d-[01]\d-[0-3]\d\b"),
    "a time of day": re.compile(r"\b[0-2]\d:[0-5]\d(?::[0-5]\d)? ?UTC\b"),
    "a commit hash": re.compile(r"\b(?=[0-9a-f]*\d)(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}\b"),
    "an issue number": re.compile(r"\bissues? #?\d+\b|(?<![\w&])#\d+\b", re.I),
}
GENERATED = {"docs/RESULTS.md": "Results", "docs/BENCHMARKS.md": "Benchmarks"}
SECTION = re.compile(r"<!-- generated: (.+?) -->\n(.*?)<!-- end generated: \1 -->\n?", re.S)
WRITTEN_BY = re.compile(r"^Written by `([^`]+)` on (\d{4}-\d\d-\d\d) \(UTC\)\.$", re.M)


def test_readme_is_for_users_not_a_log() -> None:
    """README.md: at most 300 lines, and no dates, times, commit hashes or issue numbers (the figures
    and their dates live in the generated docs/RESULTS.md and docs/BENCHMARKS.md)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    lines = text.splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines (at most {README_MAX_LINES})"
    hits = [f"line {i}: {what}: {m.group(0)!r}" for i, line in enumerate(lines, 1)
            for what, pat in LOG_PATTERNS.items() for m in pat.finditer(line)]
    assert not hits, "README.md reads like a lab notebook:\n" + "\n".join(hits)


@pytest.mark.parametrize("rel", sorted(GENERATED))
def test_generated_docs_name_the_command_that_wrote_them(rel: str) -> None:
    """docs/RESULTS.md and docs/BENCHMARKS.md hold nothing but their title, the fixed introduction and
    sections written by a command: each section names that command (one that exists, with options
    that parse, writing into this very file), the date once, and the machine."""
    import shlex

    from skid_monitor.cli import COMMANDS, build_parser
    from skid_monitor.io.generated_docs import INTRO

    text = (ROOT / rel).read_text(encoding="utf-8")
    sections = SECTION.findall(text)
    assert sections, f"{rel}: no generated section"
    outside = SECTION.sub("", text).strip()
    assert outside == f"# {GENERATED[rel]}\n\n{INTRO}", f"{rel}: text outside the generated sections:\n{outside}"
    for key, body in sections:
        written = WRITTEN_BY.findall(body)
        assert len(written) == 1, f"{rel}, section {key!r}: {len(written)} 'Written by `command` on date' lines"
        command, _date = written[0]
        prose = "\n".join(x for x in FENCE.sub("", body).splitlines() if not x.startswith("|"))  # data has dates
        assert len(LOG_PATTERNS["a date"].findall(prose)) == 1, f"{rel}, section {key!r}: more than one date"
        assert re.search(r"^- machine: .+, \d+ cores, Python \d", body, re.M), f"{rel}, {key!r}: no machine line"
        argv = shlex.split(command)
        if argv[0] == "skid-monitor":
            assert argv[1] in COMMANDS, f"{rel}, {key!r}: no command {argv[1]!r}"
            try:
                args = build_parser(argv[1]).parse_args(argv[1:])
            except SystemExit:
                pytest.fail(f"{rel}, section {key!r}: `{command}` does not parse")
            assert args.markdown == rel, f"{rel}, {key!r}: `{command}` writes {args.markdown}, not {rel}"
        else:
            tool = next((a for a in argv if a.endswith(".py")), "")
            assert (ROOT / tool).is_file(), f"{rel}, section {key!r}: `{command}` runs no script of the repository"
            assert argv[argv.index("--markdown") + 1] == rel, f"{rel}, {key!r}: `{command}` does not write {rel}"
