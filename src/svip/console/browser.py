"""A headless browser on the console's page (Playwright driving the system's Chromium), for the
console's screenshot (`svip console --screenshot`) and its browser test.

Playwright's own browser download is not used: the browser is Debian's `chromium` (installed by
scripts/setup.sh), found on PATH. WebGL runs on SwiftShader, Chromium's software renderer, so
the 3D view draws on a machine without a GPU."""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Iterator
from pathlib import Path

# SwiftShader gives WebGL without a GPU (headless Chromium has no GL otherwise).
CHROMIUM_ARGS = ("--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox")
CHROMIUM_NAMES = ("chromium", "chromium-browser")
VIEWPORT = {"width": 1280, "height": 800}


def chromium_path() -> Path:
    """The system Chromium; a FileNotFoundError that says how to install it."""
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return Path(found)
    raise FileNotFoundError(
        "no chromium on PATH (scripts/setup.sh installs Debian's chromium package)"
    )


@contextlib.contextmanager
def console_page(
    url: str, timeout_s: float = 60.0, viewport: dict[str, int] | None = None
) -> Iterator:
    """A Playwright page of a headless Chromium on `url` (`viewport` pixels, default VIEWPORT),
    once its 3D canvas and the console's panel are shown."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=str(chromium_path()), args=list(CHROMIUM_ARGS), headless=True
        )
        try:
            yield open_tab(browser.new_context(), url, timeout_s, viewport)
        finally:
            browser.close()


def open_tab(context, url: str, timeout_s: float = 60.0, viewport: dict[str, int] | None = None):
    """A new page (tab) of a browser `context` (a page's `.context`: another tab beside it) on
    `url`, once its 3D canvas and the console's panel are shown.

    What the page shows then is the server's replay of its state at the connection: a page
    applies what the server sends between its 3D frames, which a browser drawing in software
    on a loaded machine makes seconds long, and the first ones after its load far longer (20 to
    60 s seen at load 8-10). Judge it once it shows an update made after its load."""
    page = context.new_page()
    page.set_viewport_size(viewport or VIEWPORT)
    page.set_default_timeout(timeout_s * 1000)
    page.goto(url)
    page.wait_for_selector("canvas")
    page.wait_for_selector('[data-svip="run"]', state="attached")
    return page


def status_text(page, key: str) -> str:
    """The text of one of the panel's status lines (svip.console.page.STATUS_KEYS)."""
    return page.locator(f'[data-svip="{key}"]').inner_text()


def field(page, label: str):
    """The input of the panel's widget labelled `label` (viser's labels are not bound to their
    inputs, so it is found as the input of the label's row)."""
    row = f"//label[normalize-space()='{label}']/ancestor::div[.//input][1]"
    return page.locator(f"xpath={row}//input[not(@type='hidden')]").first


# The panel floats over the 3D canvas: the element holding the status lines that is placed
# over the page (absolute or fixed).
_PANEL_BOX = """() => {
  let e = document.querySelector('[data-svip="run"]');
  while (e && !['absolute', 'fixed'].includes(getComputedStyle(e).position)) e = e.parentElement;
  if (!e) return null;
  const r = e.getBoundingClientRect();
  return [r.left, r.top, r.right, r.bottom];
}"""


def panel_box(page) -> tuple[float, float, float, float] | None:
    """(left, top, right, bottom) pixels of the console's panel over the canvas, None if it
    is not found."""
    box = page.evaluate(_PANEL_BOX)
    return None if box is None else tuple(float(v) for v in box)
