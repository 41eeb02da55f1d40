"""``gmwm app`` end to end in a real headless Chromium (Debian's ``chromium``, driven by Playwright with
its executable path set; no browser is downloaded).

One app server (a subprocess, as a user starts it) serves the module; the library dataset is generated
by the app on demand at a short length. Checked: the library -> channel -> WN+GM+RW -> Fit Model loop
with both Summary tables (progress shown and the page answering while the fit runs), the KF table
equal to ``gmwm fit --json`` on the same file to the digits shown, the downloads (JSON, CSV, Kalibr
imu.yaml), the typeset model cards, no request leaving the machine; a semicolon-separated upload
without header and its 5-row preview; an upload with a text cell and the message naming its row (no
traceback); a dataset folder filling in the frequency and channels.
"""

from __future__ import annotations

import csv
import importlib.util
import io
import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

CHROMIUM = os.environ.get("GMWM_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
if not Path(CHROMIUM).exists():
    pytest.skip(f"no chromium at {CHROMIUM} (apt-get install -y chromium)", allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (pip install playwright)")
if importlib.util.find_spec("shiny") is None:  # found, not imported: the app runs in its own process
    pytest.skip("shiny is not installed", allow_module_level=True)

ROOT = Path(__file__).resolve().parents[2]
LENGTH_S = 120  # 12,000 samples at 100 Hz: a fit compiles and runs in seconds, the WV still has 12 scales
GRADE = "industrial-mems"
FIT_TIMEOUT_MS = 240_000  # a cold JAX compile on a loaded 2-core machine
FIT_DELAY_S = 4  # each fit is held this long, so that the page is seen answering while one runs


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """The app on a free port, its library folder in a temporary directory."""
    data_dir = tmp_path_factory.mktemp("app_data")
    port = _free_port()
    env = os.environ | {
        "GMWM_APP_DATA": str(data_dir),
        "GMWM_APP_LENGTH_S": str(LENGTH_S),
        "GMWM_APP_TEST_FIT_DELAY_S": str(FIT_DELAY_S),
    }
    log = open(data_dir / "server.log", "w+")  # noqa: SIM115 - closed below
    proc = subprocess.Popen(
        [sys.executable, "-m", "app", "--port", str(port)], cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT
    )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 90
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            if proc.poll() is not None or time.monotonic() > deadline:
                log.seek(0)
                proc.kill()
                pytest.fail(f"the app did not start:\n{log.read()}")
            time.sleep(0.3)
    yield {"url": url, "data": data_dir, "proc": proc}
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
    log.seek(0)
    out = log.read()
    log.close()
    assert "Traceback" not in out, out


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True)
        yield b
        b.close()


@pytest.fixture
def page(browser, server):
    """A fresh page; every request it makes is recorded, to show that nothing leaves 127.0.0.1."""
    ctx = browser.new_context(accept_downloads=True, viewport={"width": 1400, "height": 1000})
    pg = ctx.new_page()
    pg.requests = []
    pg.on("request", lambda r: pg.requests.append(r.url))
    pg.set_default_timeout(60_000)
    pg.goto(server["url"])
    pg.wait_for_selector("#fit")
    yield pg
    outside = [u for u in pg.requests if not u.startswith(server["url"]) and not u.startswith(("data:", "blob:"))]
    ctx.close()
    assert not outside, f"requests left the machine: {outside}"


def _table(page, selector) -> tuple[list[str], list[list[str]]]:
    head = [c.inner_text().strip() for c in page.locator(f"{selector} thead th").all()]
    rows = [[c.inner_text().strip() for c in r.locator("td").all()] for r in page.locator(f"{selector} tbody tr").all()]
    return head, rows


def _choose_upload(page, tmp_path, name, text, sep, header):
    page.locator("input[name=source][value=upload]").check()
    page.select_option("#sep", sep)
    if page.is_checked("#header") != header:
        page.click("#header")
    f = tmp_path / name
    f.write_text(text)
    page.set_input_files("#upload", str(f))


def test_upload_semicolon_without_header_preview(page, tmp_path):
    rows = [[f"{i}.5", f"{-i}e-3", str(2 * i)] for i in range(1, 9)]
    _choose_upload(page, tmp_path, "semi.txt", "\n".join(";".join(r) for r in rows) + "\n", "semicolon", False)
    page.wait_for_selector("#preview-table tbody tr")
    page.wait_for_function("document.querySelectorAll('#preview-table tbody tr').length === 5")
    head, body = _table(page, "#preview-table")
    assert head == ["0", "1", "2"]
    assert body == rows[:5]
    options = page.locator("#column option").all_inner_texts()
    assert options == ["column 0", "column 1", "column 2"]
    assert "8 samples" in page.inner_text("#data-info-line")
    assert page.locator("#data-error").count() == 0


def test_upload_text_cell_reports_its_row(page, tmp_path):
    text = "gyro,accel\n0.1,9.8\n0.2,9.7\nabc,9.9\n0.4,9.8\n"
    _choose_upload(page, tmp_path, "bad.csv", text, "comma", True)
    err = page.wait_for_selector("#data-error")
    msg = err.inner_text()
    assert "bad.csv: row 4, column 'gyro': 'abc' is not a number" in msg
    assert "Traceback" not in page.content()
    # Fitting it is refused on the page with the same message, not attempted.
    page.locator("input[name=terms][value=WN]").check()
    page.fill("#freq", "100")
    page.click("#fit")
    assert "row 4" in page.wait_for_selector("#fit-error").inner_text()
    # The other column is fine: the message goes once it is chosen.
    page.select_option("#column", "accel")
    page.wait_for_selector("#data-error", state="detached")


@pytest.mark.parametrize(
    "name, text, sep, message",
    [
        ("const.csv", "gyro,accel\n" + "0.5,9.8\n0.5,9.7\n0.5,9.9\n0.5,9.8\n", "comma", "is constant (every value is 0.5)"),
        ("three.csv", "gyro\n0.1\n0.2\n0.3\n", "comma", "has 3 value(s); at least 4"),
        ("semi.csv", "t;gyro\n0;0.1257\n1;0.3\n2;0.1\n3;0.2\n", "comma", "choose the separator semicolon"),
    ],
)
def test_upload_bad_input_is_a_message(page, tmp_path, name, text, sep, message):
    """The checks of gmwm fit behind the upload (issue 20): the message names the upload, no traceback."""
    _choose_upload(page, tmp_path, name, text, sep, True)
    msg = page.wait_for_selector("#data-error").inner_text()
    assert name in msg and message in msg
    assert "Traceback" not in page.content()


def test_dataset_folder_fills_frequency_and_channels(page, tmp_path):
    folder = tmp_path / "rec"
    folder.mkdir()
    (folder / "imu.csv").write_text(
        "t,gyro_x,accel_x\n" + "".join(f"{i / 50},{i % 7 - 3},{9.8 + i % 3}\n" for i in range(64))
    )
    (folder / "truth.json").write_text(json.dumps({"freq": 50.0, "files": ["imu.csv"]}))
    page.locator("input[name=source][value=folder]").check()
    page.fill("#folder_path", str(folder))
    page.press("#folder_path", "Enter")
    page.wait_for_selector("#data-info-line:has-text('64 samples')")
    assert page.locator("#column option").all_inner_texts() == ["t", "gyro_x", "accel_x"]
    assert page.input_value("#column") == "gyro_x"
    assert page.input_value("#freq") == "50" and page.input_value("#unit") == "rad/s"
    page.fill("#folder_path", str(tmp_path / "missing"))
    page.press("#folder_path", "Enter")
    assert "is not a folder" in page.wait_for_selector("#data-error").inner_text()


def _kalibr(text: str) -> dict:
    import yaml

    return yaml.safe_load(text)


@pytest.mark.slow  # 30-70 s on 2 cores: run with pytest -m slow (suite time)
def test_library_fit_equals_cli(page, server, tmp_path):
    page.select_option("#lib_name", GRADE)
    page.wait_for_function(
        "Array.from(document.querySelectorAll('#column option')).some(o => o.value === 'gyro_x')", timeout=120_000
    )
    csv_path = server["data"] / f"{GRADE}-{LENGTH_S}s-seed0" / "imu.csv"
    assert csv_path.exists()
    page.select_option("#column", "gyro_x")
    assert page.input_value("#freq") == "100"
    assert page.input_value("#unit") == "rad/s"
    for term in ("WN", "GM", "RW"):
        page.locator(f"input[name=terms][value={term}]").check()
    page.click("#fit")
    page.wait_for_selector("#fit-progress", timeout=30_000)  # progress is shown while it runs
    # ... and the page stays responsive: another channel is read and described while the fit runs.
    page.select_option("#column", "gyro_y")
    page.wait_for_selector("#data-info-line:has-text('channel gyro_y: 12000 samples')")
    assert page.locator("#fit-progress").count() == 1
    page.wait_for_function(  # its elapsed time moves on
        "(() => { const m = (document.querySelector('#fit-progress') || {}).innerText?.match(/\\((\\d+) s\\)/);"
        " return m && +m[1] >= 1; })()"
    )
    page.wait_for_selector("#kf-table", timeout=FIT_TIMEOUT_MS)
    assert page.locator("#fit-error").count() == 0
    eh, est = _table(page, "#est-table")
    kh, kf = _table(page, "#kf-table")
    assert eh[:3] == kh[:3] == ["term", "parameter", "value"] and kh[-1] == "unit"
    assert [r[:2] for r in est] == [["WN", "sigma2"], ["GM", "phi"], ["GM", "sigma2"], ["RW", "gamma2"]]
    assert [r[:2] for r in kf] == [["WN", "sqrt_q"], ["GM", "sqrt_q"], ["GM", "tau"], ["RW", "sqrt_q"]]
    assert [r[3] for r in kf] == ["rad/s/√Hz", "rad/s/√s", "s", "rad/s/√s"]
    assert "goodness-of-fit p-value" in page.inner_text("#gof")
    page.wait_for_selector("#fit_plot img")

    # The command line fits the same file, after the app so that it finds the app's compilations in the
    # persistent cache (two cold compiles side by side cost more on 2 cores than one cold and one warm).
    cli = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "faces.cli",
            "fit",
            str(csv_path),
            "--column",
            "gyro_x",
            "--freq",
            "100",
            "--model",
            "WN+GM+RW",
            "--json",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
    )
    out, _ = cli.communicate(timeout=300)
    assert cli.returncode == 0
    ref = json.loads(out)
    want = [[c["kind"], k, f"{v:.6e}"] for c in ref["components"] for k, v in c["kf"].items()]
    assert [r[:3] for r in kf] == want
    want_est = [[c["kind"], k, f"{v:.6e}"] for c in ref["components"] for k, v in c["estimated"].items()]
    assert [r[:3] for r in est] == want_est

    # Downloads: the JSON is gmwm fit --json's object; the CSV and the Kalibr file carry the same KF values.
    with page.expect_download() as dl:
        page.click("#dl_json")
    got = json.loads(Path(dl.value.path()).read_text())
    assert got.keys() == ref.keys() and got["model"] == ref["model"] and got["file"] == ref["file"]
    for a, b in zip(got["components"], ref["components"], strict=True):
        assert a["kf"] == pytest.approx(b["kf"], rel=1e-12)
    with page.expect_download() as dl:
        page.click("#dl_csv")
    rows = list(csv.DictReader(io.StringIO(Path(dl.value.path()).read_text())))
    assert [(r["term"], r["parameter"]) for r in rows] == [tuple(w[:2]) for w in want]
    assert [float(r["value"]) for r in rows] == pytest.approx(
        [v for c in ref["components"] for v in c["kf"].values()], rel=1e-12
    )
    with page.expect_download() as dl:
        page.click("#dl_yaml")
    k = _kalibr(Path(dl.value.path()).read_text())
    assert k["gyroscope_noise_density"] == pytest.approx(ref["components"][0]["kf"]["sqrt_q"], rel=1e-12)
    assert k["gyroscope_random_walk"] == pytest.approx(ref["components"][2]["kf"]["sqrt_q"], rel=1e-12)
    assert k["accelerometer_noise_density"] is None and k["update_rate"] == 100.0

    # The WV tab plots the empirical WV; the help tab's model cards are typeset (KaTeX, served locally).
    page.get_by_role("tab", name="Wavelet variance").click()
    page.wait_for_selector("#wv_plot img", timeout=120_000)
    assert "J = 12" in page.inner_text("#wv-info")
    page.get_by_role("tab", name="Help & About").click()
    page.wait_for_selector("body[data-math-rendered='1']")
    assert page.locator("#help-content .katex").count() > 50
    assert page.locator("#help-content .katex-error").count() == 0
    assert "Gauss–Markov (GM)" in page.inner_text("#help-content")
