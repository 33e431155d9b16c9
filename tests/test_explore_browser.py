"""The explorer in a real browser: `python -m drillstring_stability explore` driven by
headless Chromium (Debian's chromium and chromedriver; `make test` installs them when
missing, build/ensure_chromium.sh).  k_f changed in the form -> the boundary drawn is the
one `chart` computes for the same parameters, the one before it drawn faded; a value out
of the schema's range refused with the schema's message; a click on the chart -> the
severity shown is the severity module's at that point; a screenshot saved; the case saved
as TOML (a download) and another one loaded (an upload), the form and chart following it."""
from __future__ import annotations

import csv
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from drillstring import DrillStringParams
from drillstring.params import FIELDS
from drillstring_stability import compute_chart
from drillstring_stability.severity import RunSettings, run_point

pytestmark = [pytest.mark.browser, pytest.mark.slow]

CHROMIUM, CHROMEDRIVER = shutil.which("chromium"), shutil.which("chromedriver")
GRID = (np.linspace(5.0, 60.0, 60), np.linspace(5e3, 80e3, 60))   # the app's first chart
GUARD = 180.0   # s: longest wait for the page (a guard against a hang, not a timing)
ENV = {**os.environ, "MPLBACKEND": "Agg"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def app_url():
    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "drillstring_stability", "explore", "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ENV)
    try:
        line = proc.stdout.readline()
        assert line.startswith(f"explore: http://127.0.0.1:{port}/"), line
        url = line.split()[1]
        end = time.monotonic() + GUARD
        while True:
            try:
                urllib.request.urlopen(url, timeout=5).read()
                break
            except OSError:
                assert proc.poll() is None and time.monotonic() < end, "the explorer did not come up"
                time.sleep(0.2)
        yield url
    finally:
        proc.terminate()
        proc.wait(30)


@pytest.fixture(scope="module")
def downloads(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("downloads")


@pytest.fixture(scope="module")
def browser(downloads):
    if not (CHROMIUM and CHROMEDRIVER):
        pytest.skip("no chromium/chromedriver: `make test` installs Debian's (build/ensure_chromium.sh)")
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    options = Options()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=1800,1250"):
        options.add_argument(arg)
    options.add_experimental_option("prefs", {"download.default_directory": str(downloads),
                                              "download.prompt_for_download": False})
    driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
    yield driver
    driver.quit()


def _traces(driver) -> dict:
    """The chart's traces on the page, name -> (x, y) with NaN for gaps."""
    got = driver.execute_script(
        "const g = document.querySelector('#chart .js-plotly-plot');"
        "return g && g.data ? g.data.map(t => [t.name, t.x, t.y]) : [];")
    return {n: (np.array([np.nan if v is None else v for v in x], float),
                np.array([np.nan if v is None else v for v in y], float)) for n, x, y in got if x is not None}


def _wait(driver, condition, what: str):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, GUARD, poll_frequency=0.1).until(lambda d: condition(d), message=what)


def _field(driver, kind: str, path: str):
    from selenium.webdriver.common.by import By

    return driver.find_element(By.CSS_SELECTOR, f"[id*='\"{path}\"'][id*='\"{kind}\"']")


def _type(driver, path: str, text: str) -> None:
    from selenium.webdriver.common.keys import Keys

    box = _field(driver, "field", path)
    box.send_keys(Keys.CONTROL, "a")
    box.send_keys(text, Keys.ENTER)


def _chart_command(tmp_path: Path, setting: str) -> dict[str, np.ndarray]:
    """boundary.csv of `python -m drillstring_stability chart` on the app's grid."""
    out = tmp_path / "chart"
    r = subprocess.run([sys.executable, "-m", "drillstring_stability", "chart", "--set", setting, "--omega",
                        "5:60:60", "--wob", "5e3:80e3:60", "--no-plot", "--out", str(out)],
                       capture_output=True, text=True, env=ENV, timeout=600)
    assert r.returncode == 0, r.stderr
    with open(out / "boundary.csv") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([[float(r["omega"]), float(r["wob"])] for r in rows if r["kind"] == k]) for k in
            ("upper", "low_speed")}


def _finite(x, y) -> np.ndarray:
    m = np.isfinite(x) & np.isfinite(y)
    return np.column_stack([x[m], y[m]])


def test_the_explorer_in_a_browser(app_url, browser, downloads, tmp_path):
    browser.get(app_url)
    _wait(browser, lambda d: "W0 boundary" in _traces(d), "the first chart")
    defaults = compute_chart(DrillStringParams(), *GRID)
    x, y = _traces(browser)["W0 boundary"]
    np.testing.assert_allclose(y * 1e3, defaults.upper_boundary, rtol=1e-13)

    # k_f up: the boundary moves as `chart` computes it; the one before is drawn faded
    _type(browser, "mud.k_f", "3")
    _wait(browser, lambda d: "previous W0 boundary" in _traces(d), "the chart at k_f = 3")
    page = _traces(browser)
    chart = _chart_command(tmp_path, "mud.k_f=3")
    up_x, up_y = page["W0 boundary"]
    np.testing.assert_allclose(_finite(up_x, up_y * 1e3), chart["upper"], rtol=1e-13)
    low_x, low_y = page["low-speed boundary"]
    np.testing.assert_allclose(_finite(low_x, low_y * 1e3), chart["low_speed"], rtol=1e-13)
    np.testing.assert_allclose(page["previous W0 boundary"][1] * 1e3, defaults.upper_boundary, rtol=1e-13)
    moved = up_y * 1e3 - defaults.upper_boundary
    assert np.nanmin(moved) > 1e3              # more mud damping: the W0 boundary is higher everywhere
    assert np.nanmax(moved) > 20e3

    # a value out of the schema's range: refused in the form with the schema's message
    from selenium.webdriver.common.by import By

    _type(browser, "mud.k_f", "60")
    error = _field(browser, "error", "mud.k_f")
    _wait(browser, lambda d: error.text != "", "the form's message for k_f = 60")
    assert error.text == FIELDS["mud.k_f"].check(60.0)
    marked = _field(browser, "field", "mud.k_f").find_elements(
        By.XPATH, "ancestor-or-self::*[contains(concat(' ', @class, ' '), ' invalid ')]")
    assert marked                               # the entry is marked red
    np.testing.assert_array_equal(_traces(browser)["W0 boundary"][1], up_y)   # the chart stays
    _type(browser, "mud.k_f", "3")
    _wait(browser, lambda d: error.text == "", "k_f = 3 allowed again")

    # a click on the chart: the nonlinear run there, its severity the severity module's
    from selenium.webdriver.common.action_chains import ActionChains

    plot_area = browser.find_element(By.CSS_SELECTOR, "#chart .nsewdrag")
    ActionChains(browser).move_to_element(plot_area).click().perform()
    severity = _wait(browser, lambda d: d.find_elements(By.ID, "point-severity"), "the point's severity")[0]
    omega = float(browser.find_element(By.ID, "point-omega").get_attribute("data-value"))
    wob = float(browser.find_element(By.ID, "point-wob").get_attribute("data-value"))
    assert 5.0 < omega < 60.0 and 5e3 < wob < 80e3
    point = DrillStringParams(**{"mud.k_f": 3.0, "operating.omega": omega, "operating.wob": wob})
    ref = run_point(point, RunSettings(t_end=60.0, disturbance="rest"))
    shown = float(severity.get_attribute("data-value"))
    assert shown == pytest.approx(ref["severity"], rel=1e-12, abs=1e-15)
    assert severity.text == f"{ref['severity']:.6g}"
    assert "selected point" in _traces(browser)
    assert "done" in browser.find_element(By.ID, "job-message").text

    shot = tmp_path / "explore.png"
    browser.save_screenshot(str(shot))
    assert shot.read_bytes().startswith(b"\x89PNG")
    if os.environ.get("EXPLORE_SCREENSHOT"):           # docs/images/explore.png for the README
        shutil.copy(shot, os.environ["EXPLORE_SCREENSHOT"])

    # the case saved as TOML, another one loaded: the form and the chart follow it
    browser.find_element(By.ID, "save-case").click()
    saved = _wait(browser, lambda d: [p for p in downloads.glob("case*.toml")], "the saved case")[0]
    _wait(browser, lambda d: saved.stat().st_size > 0 and DrillStringParams.from_toml(saved), "the download")
    assert DrillStringParams.from_toml(saved) == DrillStringParams(**{"mud.k_f": 3.0})
    case = tmp_path / "thin_mud.toml"
    thin = DrillStringParams(**{"mud.k_f": 1.5, "mud.tau_y": 7.0})
    thin.to_toml(case)
    browser.find_element(By.CSS_SELECTOR, "#upload-case input[type=file]").send_keys(str(case))
    _wait(browser, lambda d: _field(d, "field", "mud.k_f").get_attribute("value") == "1.5", "the loaded case")
    assert _field(browser, "field", "mud.tau_y").get_attribute("value") == "7"
    expected = compute_chart(thin, *GRID).upper_boundary
    _wait(browser, lambda d: np.allclose(_traces(d)["W0 boundary"][1] * 1e3, expected, rtol=1e-13,
                                         equal_nan=True), "the loaded case's chart")
