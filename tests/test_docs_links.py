"""Every relative link and image in README.md and docs/ names a file of the repository: none is
broken, and none reaches outside it (../shared is not there for a user)."""
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
#: [text](target) and ![alt](target); the target up to a space (a title) or the closing parenthesis.
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)[^)]*\)")


def relative_links(page: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)  # code is not a link
    targets = (m.group(1).split("#", 1)[0] for m in LINK.finditer(text))
    return [t for t in targets if t and not re.match(r"[a-z][a-z0-9+.-]*:", t)]


def test_every_relative_link_names_a_file_inside_the_repository():
    broken, outside = [], []
    for page in PAGES:
        for target in relative_links(page):
            path = (page.parent / target).resolve()
            if not path.is_relative_to(REPO):
                outside.append(f"{page.name}: {target}")
            elif not path.exists():
                broken.append(f"{page.name}: {target}")
    assert not outside and not broken, {"outside the repository": outside, "missing": broken}


def test_the_link_pattern_finds_links_and_images():
    text = 'see [the page](docs/a.md#part) and ![shot](img/b.png "title")'
    assert LINK.findall(text) == ["docs/a.md#part", "img/b.png"]
