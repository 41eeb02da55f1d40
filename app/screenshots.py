"""Screenshots of each tab of ``gmwm app`` into ``results/app/*.png``: ``python -m app.screenshots [--out DIR]``.

Starts the app on a free port (its library folder in a temporary directory, so the run is the same on
any machine), drives Debian's chromium headless through Playwright (``$GMWM_CHROMIUM``, default
``/usr/bin/chromium``) through the seed's workflow: the industrial-MEMS library dataset, gyro_x,
WN+GM+RW with asymptotic intervals, then an upload with a text cell, and saves one picture per step.
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _wait_port(port: int, proc, timeout: float = 90) -> None:
    deadline = time.monotonic() + timeout
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return
        except OSError:
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("the app did not start") from None
            time.sleep(0.3)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m app.screenshots", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "results" / "app"))
    ap.add_argument("--length", type=float, default=600.0, help="seconds of the library dataset (default 600)")
    args = ap.parse_args(argv)
    from playwright.sync_api import sync_playwright

    chromium = os.environ.get("GMWM_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        env = os.environ | {"GMWM_APP_DATA": tmp, "GMWM_APP_LENGTH_S": f"{args.length:g}"}
        proc = subprocess.Popen([sys.executable, "-m", "app", "--port", str(port)], cwd=ROOT, env=env)
        try:
            _wait_port(port, proc)
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=chromium, headless=True)
                page = browser.new_page(viewport={"width": 1440, "height": 1500})
                page.set_default_timeout(300_000)
                page.goto(f"http://127.0.0.1:{port}")
                page.wait_for_function(
                    "Array.from(document.querySelectorAll('#column option')).some(o => o.value === 'gyro_x')"
                )
                page.select_option("#column", "gyro_x")
                page.wait_for_selector("#data-info-line:has-text(' samples')")
                page.wait_for_selector("#preview-table tbody tr")
                page.screenshot(path=str(out / "1_data.png"), full_page=True)
                page.get_by_role("tab", name="Wavelet variance").click()
                page.wait_for_selector("#wv_plot img")
                page.screenshot(path=str(out / "2_wavelet_variance.png"), full_page=True)
                for term in ("WN", "GM", "RW"):
                    page.locator(f"input[name=terms][value={term}]").check()
                page.select_option("#ci", "asymptotic")
                page.click("#fit")
                page.wait_for_selector("#fit-progress")
                page.screenshot(path=str(out / "3_fit_progress.png"))
                page.wait_for_selector("#fit_plot img")
                page.screenshot(path=str(out / "4_summary.png"), full_page=True)
                page.get_by_role("tab", name="Help & About").click()
                page.wait_for_selector("body[data-math-rendered='1']")
                page.screenshot(path=str(out / "5_help_about.png"))
                page.get_by_role("tab", name="Data").click()
                page.locator("input[name=source][value=upload]").check()
                bad = Path(tmp) / "recording.csv"
                bad.write_text("gyro;accel\n0.1;9.8\n0.2;9.7\nabc;9.9\n0.4;9.8\n")
                page.select_option("#sep", "semicolon")
                page.set_input_files("#upload", str(bad))
                page.wait_for_selector("#data-error")
                page.wait_for_selector("#preview-table tbody tr")
                page.screenshot(path=str(out / "6_upload_error.png"))
                browser.close()
        finally:
            proc.terminate()
            proc.wait(timeout=10)
    for f in sorted(out.glob("*.png")):
        print(f"wrote {f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
