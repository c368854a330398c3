"""``./kit site``: the lessons and their solutions as static HTML pages with an index, in which
every link to a page and every image resolves and nothing is loaded from another host.

The pages are built once, from the committed notebooks (no notebook is executed); the browser test
opens them in headless Chromium with the network blocked."""
import base64
import re
import shutil
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlparse

import nbformat
import numpy as np
import pytest

from zisvfm_lite.notebook_runner import SOLUTIONS_DIR, build_site, lesson_summary, notebook_sequence

#: Tag attributes from which a browser loads something (an <a href> is only a link).
_LOADS = {("script", "src"), ("img", "src"), ("link", "href"), ("iframe", "src"), ("source", "src"),
          ("video", "src"), ("audio", "src"), ("embed", "src"), ("object", "data"), ("img", "srcset")}
#: A stylesheet that loads from another host.
_CSS_REMOTE = re.compile(r"""(url\(\s*['"]?|@import\s+['"])(https?:)?//""", re.I)
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links, self.images, self.loads, self.rel = [], [], [], {}

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "a" and attrs.get("href"):
            self.links.append(attrs["href"])
            if attrs.get("rel"):
                self.rel.setdefault(attrs["rel"], set()).add(attrs["href"])
        if tag == "img" and attrs.get("src"):
            self.images.append(attrs["src"])
        self.loads += [(tag, attrs[name]) for t, name in _LOADS if t == tag and attrs.get(name)]


def _parse(page: Path) -> _Links:
    parser = _Links()
    parser.feed(page.read_text(encoding="utf-8"))
    return parser


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site") / "html"
    return out, build_site(out)


def test_the_index_links_every_lesson_and_its_solutions_with_description_and_time(site):
    out, pages = site
    assert pages[0] == out / "index.html"
    index = (out / "index.html").read_text(encoding="utf-8")
    links = _parse(out / "index.html").links
    for lesson in notebook_sequence():
        assert f"{lesson.stem}.html" in links, lesson.name
        summary = lesson_summary(lesson)
        assert summary["minutes"] and summary["description"], f"{lesson.name}: no 'Time: about N min' or no summary"
        assert f"about {summary['minutes']} min" in index and summary["description"] in index, lesson.name
    for solution in notebook_sequence(SOLUTIONS_DIR):
        assert f"solutions/{solution.stem}.html" in links, solution.name
    assert {s.name[:2] for s in notebook_sequence(SOLUTIONS_DIR)} == {p.name[:2] for p in notebook_sequence()}
    assert len(pages) == 1 + len(notebook_sequence()) + len(notebook_sequence(SOLUTIONS_DIR))
    assert "<style>" in index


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


def test_no_page_loads_anything_from_another_host(site):
    _, pages = site
    for page in pages:
        parsed = _parse(page)
        remote = [(tag, url[:80]) for tag, url in parsed.loads if not url.startswith("data:")
                  and (urlparse(url).scheme or url.startswith("//"))]
        assert not remote, f"{page.name} loads from another host: {remote}"
        css = _CSS_REMOTE.search(page.read_text(encoding="utf-8"))
        assert not css, f"{page.name}: a stylesheet loads {css.group(0)!r}..."
        assert "<script src" not in page.read_text(encoding="utf-8"), page.name


def test_every_page_links_to_the_index_and_its_neighbours(site):
    out, pages = site
    lessons, solutions = notebook_sequence(), notebook_sequence(SOLUTIONS_DIR)
    for sequence, folder, up in ((lessons, out, "index.html"), (solutions, out / "solutions", "../index.html")):
        for i, path in enumerate(sequence):
            parsed = _parse(folder / f"{path.stem}.html")
            assert up in parsed.links, path.name
            assert parsed.rel.get("prev") == ({f"{sequence[i - 1].stem}.html"} if i else None), path.name
            assert parsed.rel.get("next") == ({f"{sequence[i + 1].stem}.html"} if i + 1 < len(sequence) else None)
    for lesson in lessons:
        assert f"solutions/{lesson.name[:2]}_solutions.html" in _parse(out / f"{lesson.stem}.html").links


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


def test_equations_become_mathml_and_a_widget_its_saved_image(tmp_path):
    """A made-up lesson: its equations are MathML on the page, its widget output shows the PNG beside it."""
    png = base64.b64encode(b"\x89PNG\r\n\x1a\n" + bytes(16)).decode()
    nb = nbformat.v4.new_notebook(cells=[
        nbformat.v4.new_markdown_cell("# 00 · A lesson\n\nOne line, $\\tau \\le 0.5$.\n\nTime: about 5 min\n\n"
                                      "$$\\frac{a}{b}$$"),
        nbformat.v4.new_code_cell("viz.tau_slider()", outputs=[nbformat.v4.new_output(
            "display_data", data={"text/plain": "[slider]", "image/png": png,
                                  "application/vnd.jupyter.widget-view+json": {"model_id": "x", "version_major": 2,
                                                                               "version_minor": 0}})]),
        nbformat.v4.new_code_cell("Math('y')", outputs=[nbformat.v4.new_output(
            "display_data", data={"text/plain": "<Math>", "text/latex": "$y_1$"})])])
    nbformat.write(nb, str(tmp_path / "00_lesson.ipynb"))
    index, page = build_site(tmp_path / "site", lessons=[tmp_path / "00_lesson.ipynb"], solutions=[])
    text = page.read_text(encoding="utf-8")
    assert text.count("<math") == 3 and 'display="block"' in text and "$" not in re.sub(r"<[^>]+>", "", text)
    assert f"data:image/png;base64,{png}" in text and "widget-view" not in text
    summary = lesson_summary(tmp_path / "00_lesson.ipynb")
    assert summary["minutes"] == 5 and summary["title"] == "00 · A lesson" and "<math" in summary["description"]


def test_a_slider_saves_the_figure_of_its_start_values():
    pytest.importorskip("ipywidgets")
    import matplotlib.pyplot as plt

    from zisvfm_lite.viz import interactive

    masks = np.zeros((3, 6, 6), bool)
    masks[0, :2], masks[1, 2:4], masks[2, 4:] = True, True, True
    for widget in (interactive.tau_slider(np.zeros((6, 6, 3), np.uint8), masks, np.array([0.1, 0.5, 0.9])),
                   interactive.algorithm1_slider(np.zeros((6, 6, 3), np.uint8), masks)):
        bundle = widget._repr_mimebundle_()
        assert base64.b64decode(bundle["image/png"])[:4] == b"\x89PNG"
        assert bundle["text/plain"] == repr(widget) and "application/vnd.jupyter.widget-view+json" in bundle
    assert plt.get_fignums() == []        # the start figure is closed, not shown a second time


#: Run in each page: LaTeX left in Markdown, HTML or LaTeX output, the equations (and how many Chromium lays
#: out as MathML), and for every cell that makes a slider, whether its output shows a loaded image.
_PAGE_CHECK = r"""() => {
  const text = [...document.querySelectorAll('.jp-RenderedHTMLCommon, .jp-RenderedLatex')].map(e => {
    const c = e.cloneNode(true); c.querySelectorAll('code, pre, math').forEach(x => x.remove());
    return c.textContent; }).join('\n');
  const maths = [...document.querySelectorAll('math')];
  const sliders = [...document.querySelectorAll('.jp-CodeCell')].filter(
    c => /_slider\(/.test(c.querySelector('.jp-InputArea') ? c.querySelector('.jp-InputArea').textContent : ''));
  return {latex: text.match(/\$|\\(frac|tau|theta|mathcal|sum|le)\b/g) || [], math: maths.length,
          laidOut: maths.filter(m => m instanceof MathMLElement && m.getBoundingClientRect().width > 0).length,
          sliders: sliders.map(c => [...c.querySelectorAll('.jp-OutputArea img')].some(
            i => i.complete && i.naturalWidth > 0)),
          links: [...document.querySelectorAll('a[rel], .kit-nav a')].map(a => a.href)};
}"""


def test_the_site_works_offline_in_headless_chromium(site):
    """Network blocked: no request leaves file://, equations are laid out as MathML (no "$" left),
    each slider cell shows an image and the navigation links resolve."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (pip install "
                                   "playwright; it drives the system's Chromium, no browser download)")
    if not Path(CHROMIUM).is_file():
        pytest.skip(f"no Chromium at {CHROMIUM} (Debian: apt-get install -y chromium)")
    out, pages = site
    requests = []
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM)
        try:
            context = browser.new_context(offline=True)
            context.route("**/*", lambda route: route.continue_() if route.request.url.startswith("file:")
                          else route.abort())
            page = context.new_page()
            page.on("request", lambda request: requests.append(request.url))
            n_math = n_sliders = 0
            for path in pages:
                page.goto(path.as_uri())
                found = page.evaluate(_PAGE_CHECK)
                assert not found["latex"], f"{path.name}: equations left as LaTeX: {found['latex'][:5]}"
                assert found["laidOut"] == found["math"], f"{path.name}: {found} (MathML not laid out)"
                assert all(found["sliders"]), f"{path.name}: a slider cell shows no image (re-run the lesson)"
                for href in found["links"]:
                    assert Path(unquote(urlparse(href).path)).is_file(), f"{path.name}: {href} does not resolve"
                n_math, n_sliders = n_math + found["math"], n_sliders + len(found["sliders"])
        finally:
            browser.close()
    assert n_math >= 50 and n_sliders >= 2
    assert requests and all(urlparse(url).scheme in ("file", "data", "about", "blob") for url in requests), \
        sorted({url for url in requests if not url.startswith(("file:", "data:"))})[:5]
