"""Every document that the code, the tests or the docs cite is in the repository."""

import functools
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SKIP = {".venv", ".parl-venv", ".git", "out", "__pycache__", ".pytest_cache", ".ruff_cache"}


def _sources():
    for p in ROOT.rglob("*"):
        if p.is_file() and p.suffix in (".py", ".md", ".toml") and not SKIP & set(p.parts):
            yield p


def test_every_cited_markdown_file_exists():
    """Every .md file the sources name is in the repository, but for the ones the pipeline
    writes into a results folder of its own (``make run``'s compare_rerun.md)."""
    from reproduce.studies.reruns.commands import RERUN_FILE

    have = {p.name for p in ROOT.rglob("*.md") if not SKIP & set(p.parts)} | {RERUN_FILE}
    missing = []
    for p in _sources():
        for name in re.findall(r"[\w./-]*?([\w-]+\.md)\b", p.read_text(encoding="utf-8")):
            if name not in have:
                missing.append(f"{p.relative_to(ROOT)} cites {name}")
    assert not missing, "\n".join(sorted(set(missing)))


DOCS = sorted(
    [ROOT / "README.md", ROOT / "REPRODUCIBILITY.md", ROOT / "ARCHITECTURE.md"]
    + [p for p in (ROOT / "docs").rglob("*.md")]
    + [p for p in (ROOT / "results").rglob("*.md") if not SKIP & set(p.parts)]
)
"""The documents a reader follows links in: the three top-level ones, docs/ and every
README, table and note under results/ (written by hand or by the pipeline)."""
LINK = re.compile(r"\]\(([^)\s]+)\)")
HISTORICAL = {
    ("REPRODUCIBILITY.md", f"reproduce/{name}.py"): "e588d05"
    for name in ("bench", "train", "report", "tables")
}
"""Files a document names as they were at a commit it names ("Paths as they were then"),
since removed; checked against that commit where the git history is at hand."""


def test_every_link_in_the_docs_resolves():
    """A markdown link (to a .md, an image, a .py file, a table, a folder) resolves from
    the folder of the document that holds it; web links and anchors are not followed."""
    broken = []
    for doc in DOCS:
        for target in LINK.findall(doc.read_text(encoding="utf-8")):
            path = target.split("#")[0]
            if re.match(r"[a-z][a-z+.-]*:", target) or not path:
                continue
            if not (doc.parent / path).exists():
                broken.append(f"{doc.relative_to(ROOT)} links {target}")
    assert not broken, "\n".join(broken)


def _moved(doc: Path) -> dict[str, tuple[str, str]]:
    """What a ``PATHS.md`` beside ``doc`` says: each file a document there names as it was
    at a commit (a pre-registration, not edited after the fact) -> (commit, its path now)."""
    note = doc.parent / "PATHS.md"
    if not note.exists():
        return {}
    rows = re.findall(r"^\| `([^`]+)` \| ([0-9a-f]{7,}) \| `([^`]+)` \|$", note.read_text(), re.M)
    return {cited: (commit, now) for cited, commit, now in rows}


def test_every_image_and_python_file_the_docs_name_exists():
    """As the .md check above: every .png, .gif, .pdf or .py file a document names, linked
    or in code quotes, is in the repository: a .py path by its path (from the root or the
    document's folder), a bare name by its name. A file a pre-registration names as it was
    then is in the ``PATHS.md`` beside it, with the commit (checked there where the git
    history is at hand) and its path now (checked here)."""
    have = {p.name for p in ROOT.rglob("*") if p.is_file() and not SKIP & set(p.parts)}
    missing = []
    for doc in DOCS:
        name, moved = str(doc.relative_to(ROOT)), _moved(doc)
        cited = re.findall(r"([\w./-]*?([\w-]+\.(?:py|png|gif|pdf)))\b", doc.read_text())
        for path, file in cited:
            if path in moved:
                commit, now = moved[path]
                if not (ROOT / now).exists() or not _existed(commit, path):
                    missing.append(f"{name} names {path}: PATHS.md has it at {commit} as {now}")
                continue
            by_path = file.endswith(".py") and "/" in path
            if by_path and ((ROOT / path).exists() or (doc.parent / path).exists()):
                continue
            if not by_path and file in have:
                continue
            if (name, path) in HISTORICAL and _existed(HISTORICAL[name, path], path):
                continue
            missing.append(f"{name} names {path}")
    assert not missing, "\n".join(sorted(set(missing)))


@functools.cache
def _existed(commit: str, path: str) -> bool:
    """``path`` (from the root, or a bare name anywhere in the tree) was in ``commit``."""

    shallow = subprocess.run(["git", "rev-parse", "--is-shallow-repository"], cwd=ROOT,
                             capture_output=True, text=True)  # fmt: skip
    if shallow.returncode or shallow.stdout.strip() != "false":
        return True  # no history to check against (an exported tree, a shallow clone)
    if "/" in path:
        probe = subprocess.run(["git", "cat-file", "-e", f"{commit}:{path}"], cwd=ROOT)
        return probe.returncode == 0
    tree = subprocess.run(["git", "ls-tree", "-r", "--name-only", commit], cwd=ROOT,
                          capture_output=True, text=True).stdout.split()  # fmt: skip
    return any(t.split("/")[-1] == path for t in tree)


def test_every_path_the_docs_quote_is_in_the_repository():
    """A path quoted in code marks (`dir/name.ext`; a .py path: the test above) is in the
    repository, from the root or the document's folder, or by its name where it has moved;
    ``out/`` is what the commands write. The paper is cited by its DOI and journal page, not
    by a path outside the repository."""
    have = {p.name for p in ROOT.rglob("*") if p.is_file() and not SKIP & set(p.parts)}
    missing = []
    for doc in DOCS:
        name = str(doc.relative_to(ROOT))
        moved = _moved(doc)
        for path in re.findall(r"`([\w.-]+(?:/[\w.-]+)+\.[A-Za-z]\w*)`", doc.read_text()):
            if path.endswith(".py"):
                continue  # by its path, in test_every_image_and_python_file_the_docs_name_exists
            if path in moved and (ROOT / moved[path][1]).exists():
                continue
            if path.startswith("out/") or path.split("/")[-1] in have:
                continue
            if (ROOT / path).exists() or (doc.parent / path).exists():
                continue
            missing.append(f"{name} quotes {path}")
    assert not missing, "\n".join(sorted(set(missing)))
    paper = (ROOT / "results" / "paper" / "README.md").read_text()
    assert "https://doi.org/10.3390/math10010164" in paper
    assert "https://www.mdpi.com/2227-7390/10/1/164" in paper
