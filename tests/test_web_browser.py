"""``paratrace web`` in a real browser: Playwright drives the system's chromium (no browser
download) against a server started in a subprocess on a free localhost port.

These tests skip where ``/usr/bin/chromium`` is missing — unless ``PARATRACE_REQUIRE_BROWSER``
is set (``.ci/run`` sets it once it installed chromium), and then they fail. They wait on
conditions on the page (an image's serial number, a caption's text), never on a sleep.
"""

from __future__ import annotations

import os
import queue
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

CHROMIUM = Path(os.environ.get("PARATRACE_CHROMIUM", "/usr/bin/chromium"))
#: Seconds a page condition may take (a fresh numba cache compiles the torus's kernels).
WAIT_MS = 240_000
#: The render pass of these tests: small (fast), but many pixels per image pixel on screen.
SIZE = (60, 45)

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM.exists():
        if os.environ.get("PARATRACE_REQUIRE_BROWSER"):
            pytest.fail(f"PARATRACE_REQUIRE_BROWSER is set but {CHROMIUM} is missing")
        pytest.skip(f"{CHROMIUM} is missing (and PARATRACE_REQUIRE_BROWSER is unset)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM),
                              args=["--no-sandbox", "--disable-gpu"])
        yield b
        b.close()


def _wait_for_line(proc, pattern: str, seconds: float) -> str:
    """Read the server's output (in a thread, line by line) until a line matches; fail
    at the deadline or when the server exits first."""
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in iter(proc.stdout.readline, "")]
                     + [lines.put(None)], daemon=True).start()
    seen = []
    deadline = time.monotonic() + seconds
    while (left := deadline - time.monotonic()) > 0:
        try:
            line = lines.get(timeout=left)
        except queue.Empty:
            break
        if line is None:
            break
        seen.append(line)
        if re.search(pattern, line):
            return line
    raise AssertionError(f"the server never printed {pattern!r}; it said:\n{''.join(seen)}")


@pytest.fixture
def server():
    """``paratrace web torus`` on a free port; its URL. Killed by pid afterwards."""
    from paratrace.app.web import free_port

    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "paratrace.app.cli", "web", "torus", "--port", str(port),
         "--host", "127.0.0.1", "--size", f"{SIZE[0]}x{SIZE[1]}"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        _wait_for_line(proc, rf"127\.0\.0\.1:{port}", WAIT_MS / 1000)
        yield f"http://127.0.0.1:{port}/"
    finally:
        proc.kill()
        proc.wait(timeout=30)
        proc.stdout.close()


@pytest.fixture
def page(browser, server):
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    page.set_default_timeout(WAIT_MS)
    page.goto(server)
    page.wait_for_selector("#render[src^='data:image/png']")
    page.wait_for_function("document.querySelector('#status').textContent.includes('parts')")
    yield page
    page.close()


def _serial(page) -> int:
    return int(page.locator("#image-serial").text_content())


def _wait_serial_above(page, serial: int) -> None:
    page.wait_for_function(
        f"Number(document.querySelector('#image-serial').textContent) > {serial}")


def _type(page, field: str, text: str) -> None:
    box = page.locator(f"#field-{field}")
    box.fill(text)
    box.press("Enter")


def test_typing_a_formula_redraws_and_a_bad_one_says_why_and_keeps_the_image(page):
    before = page.locator("#render").screenshot()
    serial = _serial(page)
    _type(page, "z", "0.5*r*sin(v)")                 # a flatter torus
    _wait_serial_above(page, serial)
    page.wait_for_function("document.querySelector('#status').textContent.includes('exact')")
    after = page.locator("#render").screenshot()
    assert after != before
    assert page.locator("#error").is_hidden()
    serial = _serial(page)
    _type(page, "z", "r*sinn(v)")
    page.wait_for_selector("#error:has-text('sinn')")
    error = page.locator("#error").inner_text()
    assert "did you mean 'sin'" in error and "\n" not in error.strip()
    # beside the field, in red (vuetify's error state of the field)
    field = page.locator(".v-input:has(#field-z)")
    assert "did you mean 'sin'" in field.inner_text()
    assert "v-input--error" in field.get_attribute("class")
    assert _serial(page) == serial                   # not traced again: the image stays
    assert page.locator("#render").screenshot() == after


def test_level_slider_changes_the_box_count(page):
    from paratrace.app.model import Model

    model = Model("torus", size=SIZE)           # the same tree, built here
    counts = model.boxes
    caption = page.locator("#view-caption")
    assert f"{counts.count(9)} {model.enclosure_kind(9)}, level 9" in caption.inner_text()
    thumb = page.locator(".v-input:has(#level) .v-slider-thumb")
    thumb.focus()
    thumb.press("ArrowLeft")
    thumb.press("ArrowLeft")
    page.wait_for_selector("#view-caption:has-text('level 7')")
    assert f"{counts.count(7)} {model.enclosure_kind(7)}, level 7" in caption.inner_text()
    assert counts.count(7) != counts.count(9)


def test_clicking_a_pixel_shows_its_ray(page):
    image = page.locator("#render")
    box = image.bounding_box()
    image.click(position={"x": box["width"] * 0.5, "y": box["height"] * 0.5})
    i, j = SIZE[0] // 2, SIZE[1] // 2
    page.wait_for_selector(f"#inspector:has-text('pixel ({i}, {j})')")
    text = page.locator("#inspector").inner_text()
    assert "enclosures tested" in text and "hit t = " in text and "Newton steps" in text
    assert page.locator(".pixel-marker").count() == 2       # on the render and the heatmap
    heat = page.locator("#heat")
    box = heat.bounding_box()
    heat.click(position={"x": box["width"] * 0.1, "y": box["height"] * 0.1})
    page.wait_for_selector(f"#inspector:has-text('pixel ({SIZE[0] // 10}, {SIZE[1] // 10})')")
    assert "no hit" in page.locator("#inspector").inner_text()     # the corner: background


def test_clicking_a_box_shows_its_construction_and_a_drag_does_not(page):
    view = page.locator("#view")
    box = view.bounding_box()
    x, y = box["x"] + 0.5 * box["width"], box["y"] + 0.85 * box["height"]  # the ring's front
    page.mouse.click(x, y)
    page.wait_for_selector("#inspector:has-text('part ')")
    text = page.locator("#inspector").inner_text()
    assert "(level 9)" in text and "corner ratio" in text and "parallelepiped volume" in text
    page.locator("text=clear").click()
    page.wait_for_selector("#inspector", state="hidden")
    serial = _serial(page)
    page.mouse.move(x, y)                      # a drag turns the view and traces it again
    page.mouse.down()
    page.mouse.move(x + 60, y - 20, steps=5)
    page.mouse.up()
    _wait_serial_above(page, serial)
    assert page.locator("#inspector").is_hidden()


def test_a_slider_change_shows_a_preview_first_then_the_full_image(page, record_property):
    # every change of the render caption, with the page's clock
    page.evaluate("""() => {
        window.__captions = [];
        const el = document.querySelector('#render-caption');
        new MutationObserver(() => window.__captions.push(
            [performance.now(), el.textContent])).observe(
            el, {childList: true, characterData: true, subtree: true});
    }""")
    serial = _serial(page)
    thumb = page.locator(".v-input:has(#max-iterations) .v-slider-thumb")
    thumb.focus()
    start = page.evaluate("performance.now()")
    thumb.press("ArrowLeft")                       # one Newton iteration fewer: traced again
    _wait_serial_above(page, serial)
    end = page.evaluate("performance.now()")
    captions = page.evaluate("window.__captions")
    kinds = [text.split()[1] for _, text in captions]
    assert "preview" in kinds and kinds[-1] == "ray"            # "(b) preview ...", "(b) ray"
    assert kinds.index("preview") < len(kinds) - 1
    preview_ms = next(t for t, text in captions if "preview" in text) - start
    full_ms = captions[-1][0] - start
    record_property("slider_to_preview_ms", round(preview_ms))
    record_property("slider_to_full_image_ms", round(full_ms))
    print(f"\nslider change -> preview {preview_ms:.0f} ms, -> full image {full_ms:.0f} ms "
          f"(waited {end - start:.0f} ms)")


def test_two_tabs_on_one_server_show_one_state(browser, server, page):
    # README "One server, one user": a second tab is a second view of the same session
    other = browser.new_page(viewport={"width": 1400, "height": 900})
    try:
        other.set_default_timeout(WAIT_MS)
        other.goto(server)
        other.wait_for_selector("#view-caption:has-text('level 9')")
        thumb = page.locator(".v-input:has(#level) .v-slider-thumb")
        thumb.focus()
        thumb.press("ArrowLeft")
        other.wait_for_selector("#view-caption:has-text('level 8')")
    finally:
        other.close()


def test_downloads_from_the_page(page, tmp_path):
    import tomllib

    with page.expect_download() as toml:
        page.locator("#download-toml").click()
    data = tomllib.loads(Path(toml.value.path()).read_text())
    assert data["name"] == "Torus" and data["z"] == "r*sin(v)"
    assert toml.value.suggested_filename == "torus.toml"
    with page.expect_download() as png:
        page.locator("#download-png").click()
    assert Path(png.value.path()).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
