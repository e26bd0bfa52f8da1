"""The shop console in a real browser (Debian's headless Chromium through Selenium): a job
uploaded from the page runs to the end, another is paused, resumed and stopped with STOP,
a jog is confirmed in the browser's own dialog, and a request without the token fails."""

import os
import shutil
import time
from pathlib import Path

import httpx
import pytest

from tests.browser import webdriver
from tests.cli.console_server import ConsoleServer
from tests.drivers.jobs import eventually, job

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.browser  # Chromium drives the page (CI runs it; locally -m browser)


@pytest.fixture
def page(tmp_path):
    server = ConsoleServer(tmp_path / "q.db", {"a": "sim://?time_scale=0.3&baud=2000000&status_mask=3",
                                              "b": "sim://?time_scale=0.002&baud=2000000&status_mask=3"},
                           token="shop-floor")
    driver = webdriver(tmp_path / "profile")
    driver.implicitly_wait(0)
    try:
        yield server, driver
    finally:
        driver.quit()
        server.close()


def wait_for(driver, css, check=lambda e: True, timeout=30.0, what=None):
    from selenium.webdriver.common.by import By

    def found():
        try:
            els = driver.find_elements(By.CSS_SELECTOR, css)
            return els and check(els[0]) and els[0]
        except Exception:  # noqa: BLE001 - the page re-renders rows as events arrive
            return False

    eventually(found, timeout, what or css)
    return driver.find_elements(By.CSS_SELECTOR, css)[0]


def click(driver, css):
    """Click what ``css`` finds; found again if the page re-rendered it in between."""
    from selenium.common.exceptions import StaleElementReferenceException

    def clicked():
        try:
            e = wait_for(driver, css)
            driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", e)  # not under the header
            e.click()
            return True
        except StaleElementReferenceException:
            return False

    eventually(clicked, 30.0, f"a click on {css}")


def test_the_console_in_chromium(page, tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    server, driver = page
    driver.get(f"{server.base}/?token=shop-floor")
    wait_for(driver, "#link", lambda e: e.text == "live", what="the event stream live")
    wait_for(driver, "#state-a", lambda e: e.text == "Idle")
    wait_for(driver, "#state-b", lambda e: e.text == "Idle")

    # upload a job for b from the page: it runs to the end
    short = tmp_path / "short.gcode"
    short.write_text("\n".join(job(8)) + "\n")
    Select(driver.find_element(By.ID, "upload-laser")).select_by_value("b")
    driver.find_element(By.ID, "upload-files").send_keys(str(short))
    click(driver, "#upload-button")
    wait_for(driver, "#upload-result", lambda e: e.text == "queued: job 1 (press start in the queue)")
    wait_for(driver, "#job-row-1 .job-state", lambda e: e.text == "paused", what="job 1 waiting for its start")
    assert server.lasers["b"].sim.sim.laser == []  # nothing cut before the operator says so
    click(driver, "#job-row-1 .job-start")
    driver.switch_to.alert.accept()
    wait_for(driver, "#history .job-state", lambda e: e.text == "done", what="job 1 done in the history")
    assert len(server.lasers["b"].sim.sim.laser) > 0

    # a long job for a: pause and resume it from the page, then STOP it
    long = tmp_path / "long.gcode"
    long.write_text("\n".join(job(60)) + "\n")
    Select(driver.find_element(By.ID, "upload-laser")).select_by_value("a")
    driver.find_element(By.ID, "upload-files").send_keys(str(long))
    click(driver, "#upload-start")  # this one starts as soon as it is checked
    click(driver, "#upload-button")
    wait_for(driver, "#upload-result", lambda e: e.text == "queued: job 2")  # the form was cleared after job 1
    sim = server.lasers["a"].sim.sim
    wait_for(driver, "#job-a", lambda e: "lines" in e.text and "(0.0 %)" not in e.text, what="job 2 under way")
    assert "/60, " in driver.find_element(By.ID, "job-a").text  # the contour of 60 in progress
    assert driver.find_element(By.CSS_SELECTOR, "#m-a button.motion").get_attribute("disabled")  # while it runs
    click(driver, "#job-row-2 .job-pause")  # a feed hold: the job stays the laser's, where it is
    wait_for(driver, "#job-row-2 .job-state", lambda e: e.text == "held")
    wait_for(driver, "#state-a", lambda e: e.text == "Hold:0", what="the laser resting in the hold")
    paused = len(sim.laser)
    time.sleep(0.5)
    assert len(sim.laser) == paused and not sim.laser_on and sim.resets == []
    assert driver.find_element(By.ID, "job-a").text.startswith("job 2:")
    click(driver, "#job-row-2 .job-resume")
    wait_for(driver, "#job-a", lambda e: "job 2" in e.text, what="job 2 running again")
    eventually(lambda: len(sim.laser) > paused, what="cutting again")
    # the page closes: the job goes on; the page opened again picks it up where it is
    driver.get("about:blank")
    away = len(sim.laser)
    eventually(lambda: len(sim.laser) > away + 3, what="the job going on with no page open")
    driver.get(f"{server.base}/?token=shop-floor")
    wait_for(driver, "#link", lambda e: e.text == "live", what="the page live again")
    wait_for(driver, "#job-a", lambda e: e.text.startswith("job 2:"), what="the page showing job 2 again")
    eventually(lambda: driver.execute_script("return (paths[2] || {path: []}).path.length") > 1000,
               what="job 2's drawing loaded")  # from the details stored at upload
    time.sleep(0.5)
    driver.execute_script("window.scrollTo(0, 0)")
    driver.save_screenshot(str(tmp_path / "console.png"))
    driver.execute_script("window.scrollTo(0, document.body.scrollHeight)")
    click(driver, "#top-stop-a")  # the header's STOP, in view wherever the page is scrolled
    wait_for(driver, "#job-row-2 .job-state", lambda e: e.text == "interrupted", what="job 2 interrupted")
    wait_for(driver, "#job-a", lambda e: e.text == "no job running", what="the worker done stopping")
    # the card keeps what the stop found, and the queue held, until the operator says otherwise
    wait_for(driver, "#notice-a", lambda e: e.is_displayed() and "laser off confirmed" in e.text)
    assert "queue held: STOP at" in wait_for(driver, "#held-a", lambda e: e.is_displayed()).text
    assert driver.title.startswith("a: job 2 long.gcode: interrupted")  # the tab says so too
    stopped = len(sim.laser)
    time.sleep(0.5)
    assert len(sim.laser) == stopped and not sim.laser_on  # the beam is off and stays off
    resume = int(driver.find_element(By.CSS_SELECTOR, "#job-row-2 .resume").text)
    assert resume > 1

    # a jog, confirmed in the browser's dialog, once the job is no longer running
    wait_for(driver, "#m-a button.motion", lambda e: e.get_attribute("disabled") is None, what="buttons enabled")
    before = sim.position()
    buttons = [b for b in driver.find_elements(By.CSS_SELECTOR, "#m-a button.motion") if b.text == "→"]
    buttons[0].click()
    driver.switch_to.alert.accept()
    eventually(lambda: sim.position()[0] == pytest.approx(before[0] + 10.0), what="the jog made")

    click(driver, "#dismiss-a")
    wait_for(driver, "#notice-a", lambda e: not e.is_displayed(), what="the notice dismissed")
    click(driver, "#release-a")
    driver.switch_to.alert.accept()
    wait_for(driver, "#held-a", lambda e: not e.is_displayed(), what="the queue released")
    assert server.lasers["a"].view.held == ""

    # without the token the API refuses the page's own calls
    assert httpx.get(f"{server.base}/api/state", timeout=10).status_code == 401
    shot = tmp_path / "console.png"
    assert shot.stat().st_size > 10_000
    if os.environ.get("SFS_CAM_UPDATE_SCREENSHOT"):
        shutil.copy(shot, ROOT / "docs" / "console.png")


def test_unlock_and_home_from_the_page(tmp_path):
    """A laser that starts in Alarm (homing on): its card says so, unlock asks first and
    says what it cleared, home asks first and homes."""
    from selenium.webdriver.common.by import By

    server = ConsoleServer(tmp_path / "q.db", {"c": "sim://?homing=1&time_scale=0.01&status_mask=3"})
    driver = webdriver(tmp_path / "profile")
    try:
        sim = server.lasers["c"].sim.sim
        driver.get(f"{server.base}/?token={server.token}")
        wait_for(driver, "#state-c", lambda e: e.text == "Alarm")
        buttons = {b.text: b for b in driver.find_elements(By.CSS_SELECTOR, "#m-c button.motion")}
        buttons["unlock"].click()
        driver.switch_to.alert.dismiss()  # not confirmed: nothing is sent
        time.sleep(0.5)
        assert sim.state == "Alarm"
        buttons["unlock"].click()
        driver.switch_to.alert.accept()
        wait_for(driver, "#reply-c", lambda e: "the position may be wrong: home ($H) before cutting" in e.text)
        wait_for(driver, "#state-c", lambda e: e.text == "Idle")
        buttons["home"].click()
        driver.switch_to.alert.accept()
        wait_for(driver, "#reply-c", lambda e: e.text == "homed: Idle", what="the homing reply")
        assert sim.position() == pytest.approx((0.0, 0.0))
    finally:
        driver.quit()
        server.close()


def test_the_work_origin_is_set_from_the_page_and_jobs_are_cut_from_it(tmp_path):
    """Jog to the sheet's corner (X100 Y100), "origin here" (asked first): the card shows the
    origin, a job's cuts land there; a job that would leave the bed from there is refused before it
    moves, and says why."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    server = ConsoleServer(tmp_path / "q.db", {"c": "sim://?time_scale=0.002&baud=2000000&status_mask=3"})
    driver = webdriver(tmp_path / "profile")
    try:
        sim = server.lasers["c"].sim.sim
        driver.get(f"{server.base}/?token={server.token}")
        wait_for(driver, "#state-c", lambda e: e.text == "Idle")
        Select(driver.find_element(By.ID, "step-c")).select_by_value("50")
        for arrow in ("→", "→", "↑", "↑"):
            at = sim.position()
            [b for b in driver.find_elements(By.CSS_SELECTOR, "#m-c button.motion") if b.text == arrow][0].click()
            driver.switch_to.alert.accept()
            eventually(lambda at=at: sim.position() != at and sim.state == "Idle", what=f"the jog {arrow}")
        assert sim.position() == pytest.approx((100.0, 100.0))
        click(driver, "#origin-c")
        driver.switch_to.alert.dismiss()  # not confirmed: nothing changes
        time.sleep(0.3)
        assert sim.modal.offsets[0] == [0.0, 0.0]
        click(driver, "#origin-c")
        driver.switch_to.alert.accept()
        wait_for(driver, "#reply-c", lambda e: "work origin G54 at X100.000 Y100.000" in e.text)
        wait_for(driver, "#where-c", lambda e: "work origin X 100.00 Y 100.00" in e.text)

        small = tmp_path / "small.gcode"
        small.write_text("\n".join(job(8)) + "\n")  # squares over 230 x 20 mm from its own zero
        Select(driver.find_element(By.ID, "upload-laser")).select_by_value("c")
        driver.find_element(By.ID, "upload-files").send_keys(str(small))
        click(driver, "#upload-start")
        click(driver, "#upload-button")
        wait_for(driver, "#job-row-1 .job-state", lambda e: e.text == "done", what="the job cut from the origin")
        xs = [p[0] for s in sim.laser for p in (s.start, s.end)]
        ys = [p[1] for s in sim.laser for p in (s.start, s.end)]
        assert min(xs) == pytest.approx(100.0) and min(ys) == pytest.approx(100.0)
        assert max(xs) == pytest.approx(330.0)

        wide = tmp_path / "wide.gcode"  # 550 mm from its own zero: on the bed, but not from X100
        wide.write_text("\n".join(["G21 G90", "M4 S0 F1000", "G0 X0 Y0", "G1 X550 Y0 S500", "M5"]) + "\n")
        cut = len(sim.laser)
        driver.find_element(By.ID, "upload-files").send_keys(str(wide))
        click(driver, "#upload-button")  # on the bed from machine zero, so the upload takes it
        wait_for(driver, "#upload-result", lambda e: e.text.startswith("queued: job"))
        wait_for(driver, "#job-row-2 .job-state", lambda e: e.text == "failed", what="the wide job refused")
        msg = driver.find_element(By.CSS_SELECTOR, "#job-row-2 .message").text
        assert "work origin G54 at X100.000 Y100.000" in msg and "X650.0 Y100.0, off the" in msg, msg
        assert len(sim.laser) == cut  # nothing cut
    finally:
        driver.quit()
        server.close()
