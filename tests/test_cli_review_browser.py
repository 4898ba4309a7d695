"""The review page in a real headless browser (Debian's chromium driven by Playwright):
the 3D canvas draws, candidates are accepted and rejected with the keyboard and the buttons,
Finish writes exactly the accepted ones (read back with the project's reader)."""

import io
import subprocess

import pytest
from PIL import Image, ImageChops
from playwright.sync_api import sync_playwright

import arcade

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking"]


@pytest.fixture(scope="module")
def candidates(cli, tmp_path_factory):
    d = tmp_path_factory.mktemp("review")
    demo, cands = d / "demo.mcap", d / "candidates.mcap"
    subprocess.run([cli, "demo", "--task", "reach", "--seed", "1", "-o", demo], check=True)
    subprocess.run(
        [cli, "generate", demo, "-n", "5", "--seed", "3", "-o", cands],
        check=True,
        capture_output=True,
    )
    return demo, cands


def start_review(cli, demo, cands, out):
    proc = subprocess.Popen(
        # The command: the candidates file carries its demonstration (role original).
        [cli, "review", cands, "-o", out],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    url = proc.stdout.readline().strip()
    assert url.startswith("http://127.0.0.1:"), (url, proc.stderr.read() if proc.poll() else "")
    return proc, url


def image_stats(png: bytes):
    img = Image.open(io.BytesIO(png)).convert("RGB")
    colors = img.getcolors(maxcolors=1 << 20) or []
    return img, len(colors)


def test_review_page_draws_and_records_decisions(cli, candidates, tmp_path):
    demo, cands = candidates
    out = tmp_path / "accepted.mcap"
    proc, url = start_review(cli, demo, cands, out)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = browser.new_page(viewport={"width": 1200, "height": 720})
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url)
            page.wait_for_selector("body[data-ready='1'], body[data-error]", timeout=30_000)
            # No WebGL is a failure, not a skip: the page exists to draw.
            assert page.evaluate("document.body.dataset.error") is None, page.evaluate(
                "document.body.dataset.error"
            )
            assert page.evaluate("!!document.getElementById('canvas').getContext('webgl')")
            assert "decided 0" in page.inner_text("#counter")

            # The canvas draws: many colours, not one background.
            canvas = page.locator("#canvas")
            page.evaluate("window.arcadeReview.playing = false")
            scrub = "(v) => { const s = document.getElementById('scrub'); s.value = v; s.dispatchEvent(new Event('input')); }"
            page.evaluate(scrub, "0")
            page.wait_for_timeout(300)
            first, n_colors = image_stats(canvas.screenshot())
            assert n_colors > 200, n_colors
            w, h = first.size
            centre = first.crop((w // 4, h // 4, 3 * w // 4, 3 * h // 4))
            assert len(centre.getcolors(maxcolors=1 << 20) or []) > 50
            # Scrubbing to the end moves the robot: the drawing follows the server's link poses.
            last = page.evaluate("window.arcadeReview.candidate.times_s.length - 1")
            page.evaluate(scrub, str(last))
            page.wait_for_timeout(300)
            moved, _ = image_stats(canvas.screenshot())
            changed = (
                ImageChops.difference(first, moved).convert("L").point(lambda v: 255 * (v > 30))
            )
            diff = changed.histogram()[255]
            assert diff > 500, diff

            def decided(n):
                page.wait_for_selector(f"body[data-decided='{n}']", timeout=10_000)

            def shown():
                return int(page.evaluate("document.body.dataset.shown"))

            assert shown() == 0
            page.keyboard.press("a")  # candidate 0 accepted (keyboard)
            decided(1)
            page.wait_for_selector("body[data-shown='1']")
            page.click("#reject")  # candidate 1 rejected (button)
            decided(2)
            page.wait_for_selector("body[data-shown='2']")
            page.keyboard.press("r")  # candidate 2 rejected (keyboard)
            decided(3)
            page.wait_for_selector("body[data-shown='3']")
            page.click("#accept")  # candidate 3 accepted (button)
            decided(4)
            page.wait_for_selector("body[data-shown='4']")
            page.keyboard.press("ArrowLeft")
            page.wait_for_selector("body[data-shown='3']")
            page.keyboard.press("ArrowRight")
            page.wait_for_selector("body[data-shown='4']")
            assert page.is_disabled("#finish")
            page.keyboard.press("a")  # candidate 4 accepted (keyboard)
            decided(5)
            assert "decided 5 · accepted 3" in page.inner_text("#counter")
            assert page.is_enabled("#finish")
            page.click("#finish")
            page.wait_for_selector("body[data-finished='1']", timeout=20_000)
            assert "3 of 5 accepted" in page.inner_text("#message")
            assert not errors, errors
            browser.close()
        assert proc.wait(timeout=20) == 0, proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()

    written = arcade.load_dataset(out)
    source = arcade.load_dataset(cands)
    ids = [e.meta["id"] for e in written.episodes]
    cand_ids = [e.meta["id"] for e in source.episodes if e.meta["role"] != "original"]
    assert source.episodes[0].meta["role"] == "original"
    demo_id = arcade.load_dataset(demo).episodes[0].meta["id"]
    assert ids == [demo_id, cand_ids[0], cand_ids[3], cand_ids[4]]
    assert [e.meta["role"] for e in written.episodes] == ["original"] + ["accepted"] * 3
    assert all(e.meta["accepted"] is True for e in written.episodes[1:])
