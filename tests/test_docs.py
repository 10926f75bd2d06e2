"""The documentation stands on its own: no reference outside the repository, and every relative
link of the Markdown files points at a file that is there."""

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _tracked():
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip("not a git checkout")
    return [ROOT / p for p in out.stdout.split()]


#: What a clone does not have: the folder beside the repository and the specification in it
#: (spelled in pieces, so that this file does not contain them either).
_OUTSIDE = (".." + "/shared", "SPEC" + ".md")


def test_nothing_points_outside_the_repository():
    bad = []
    for path in _tracked():
        if path.suffix in (".png", ".gif", ".npz") or not path.is_file():
            continue
        text = path.read_text(errors="ignore")
        if any(word in text for word in _OUTSIDE):
            bad.append(path.relative_to(ROOT))
    assert not bad, bad


@pytest.mark.parametrize("doc", ["README.md", "reports/paper_reproduction.md"]
                         + sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md")))
def test_relative_links_resolve(doc):
    path = ROOT / doc
    links = [t for t in LINK.findall(path.read_text()) if "://" not in t and not t.startswith("#")]
    assert links, f"{doc} has no links to check"
    missing = [t for t in links if not (path.parent / t.split("#")[0]).exists()]
    assert not missing, missing
