"""``./kit site``: the lessons and their solutions as static HTML pages with an index, in which
every link to a page and every image resolves."""
import base64
import re
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

from zisvfm_lite.notebook_runner import build_site, notebook_sequence, solution_notebooks


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links, self.images = [], []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "a" and attrs.get("href"):
            self.links.append(attrs["href"])
        if tag == "img" and attrs.get("src"):
            self.images.append(attrs["src"])


def _parse(page: Path) -> _Links:
    parser = _Links()
    parser.feed(page.read_text(encoding="utf-8"))
    return parser


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site") / "html"
    return out, build_site(out)


def test_the_index_links_every_lesson_and_its_solutions(site):
    out, pages = site
    assert pages[0] == out / "index.html"
    links = _parse(out / "index.html").links
    for lesson in notebook_sequence():
        assert f"{lesson.stem}.html" in links, lesson.name
    for solution in solution_notebooks():
        assert f"solutions/{solution.stem}.html" in links, solution.name
    assert len(pages) == 1 + len(notebook_sequence()) + len(solution_notebooks())


def test_every_page_and_image_link_resolves(site):
    out, pages = site
    n_images = 0
    for page in pages:
        parsed = _parse(page)
        for href in parsed.links:
            url = urlparse(href)
            if url.scheme in ("http", "https", "mailto") or href.startswith("#"):
                continue
            target = (page.parent / unquote(url.path)).resolve()
            assert target.is_file(), f"{page.name}: link {href!r} does not resolve"
        for src in parsed.images:
            if src.startswith("data:image/"):
                header, _, payload = src.partition(",")
                data = base64.b64decode(payload, validate=True)
                assert data[:4] in (b"\x89PNG", b"\xff\xd8\xff\xe0", b"\xff\xd8\xff\xdb"), f"{page.name}: bad image"
                n_images += 1
            else:
                assert not urlparse(src).scheme, f"{page.name}: image {src[:60]!r} needs the network"
                assert (page.parent / unquote(src)).is_file(), f"{page.name}: image {src!r} does not resolve"
    assert n_images >= 20          # the lessons' figures are embedded in the pages


def test_every_lesson_page_links_back_to_the_index(site):
    out, pages = site
    for page in pages[1:]:
        back = "../index.html" if page.parent.name == "solutions" else "index.html"
        assert back in _parse(page).links, page.name


def test_build_site_refuses_a_folder_that_holds_files(tmp_path):
    (tmp_path / "keep.txt").write_text("a user's file")
    with pytest.raises(ValueError, match="already holds files"):
        build_site(tmp_path)
    assert (tmp_path / "keep.txt").read_text() == "a user's file"


def test_pages_carry_the_lesson_text(site):
    out, _ = site
    lesson = notebook_sequence()[0]
    text = (out / f"{lesson.stem}.html").read_text(encoding="utf-8")
    assert re.search(r"Overview and data", text) and "doi.org/10.1109/TRO.2025.3539198" in text
