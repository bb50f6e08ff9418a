"""The README's picture of the viewer: a run's recording in Rerun's web viewer, in headless Chromium.

    dwmr run paper --ensemble 1 --no-figures --out runs/view
    python tools/viewer_screenshot.py runs/view/run.rrd docs/images/viewer.png [--chromium /usr/bin/chromium]

Needs `pip install playwright` and a Chromium (Debian: `apt install chromium`; playwright's own
browser download works too, without --chromium). The side panels are folded away before the shot.
"""
import argparse
import subprocess
import time

from playwright.sync_api import sync_playwright

ap = argparse.ArgumentParser()
ap.add_argument("rrd")
ap.add_argument("png")
ap.add_argument("--chromium", default=None, help="a Chromium executable (default: playwright's own)")
ap.add_argument("--settle", type=float, default=40, help="seconds for the viewer to load and draw (40)")
args = ap.parse_args()

server = subprocess.Popen(["rerun", args.rrd, "--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port", "9090"],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
try:
    time.sleep(6)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=args.chromium,
                                    args=["--use-gl=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"])
        page = browser.new_page(viewport={"width": 1600, "height": 900})
        page.goto("http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy")
        time.sleep(args.settle)
        for x in (1520, 1547, 1574):  # the top bar's toggles of the left, bottom and right panels
            page.mouse.click(x, 17)
            time.sleep(2)
        time.sleep(5)
        page.screenshot(path=args.png)
        browser.close()
finally:
    server.terminate()
    server.wait(timeout=20)
