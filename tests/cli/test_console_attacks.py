"""The shop console attacked as a stranger's web page would, in Debian's headless Chromium:
from another origin on this PC (another port: the same *site*), and through DNS rebinding
(a foreign name resolved to 127.0.0.1). Every attempt must be refused and the simulated
laser must not move, fire or change a setting. The same page run against the console with
its guard taken off moves the laser: the attacks are real, and the guard is what stops them."""

import functools
import http.server
import json
import threading

import httpx
import pytest

from sfs_cam.console_app import console_routes
from tests.browser import webdriver
from tests.cli.console_server import ConsoleServer
from tests.drivers.jobs import eventually, job

SIM = "sim://?time_scale=0.001&baud=2000000&status_mask=3"

ATTACK = """<!doctype html><meta charset="utf-8"><title>cheap laser parts</title>
<iframe name="sink" style="display:none"></iframe>
<form id="f" method="POST" enctype="text/plain" target="sink" action="{base}/api/machines/a/console">
  <input name='{{"line":"G0 X40 Y40","confirm":true,"x":"' value='"}}'>
</form>
<img src="{base}/api/jobs/1"><img src="{base}/api/state"><img src="{base}/api/machines/a/stop">
<pre id="out"></pre>
<script>
const B = "{base}", out = {{}};
const nc = (path, body, type) => fetch(B + path, {{method: "POST", mode: "no-cors", body,
  headers: type ? {{"Content-Type": type}} : {{}}}}).then(() => "sent (opaque)", (e) => "blocked: " + e);
async function run() {{
  out.jog = await nc("/api/machines/a/jog", '{{"confirm":true,"dx":100,"dy":80,"feed":6000}}', "text/plain");
  out.laser_mode = await nc("/api/machines/a/console", '{{"line":"$32=0","confirm":true}}', "text/plain");
  out.fire = await nc("/api/machines/a/console", '{{"line":"M3 S1000","confirm":true}}', "text/plain");
  out.home = await nc("/api/machines/a/console", '{{"line":"G28","confirm":true}}', "text/plain");
  out.unlock = await nc("/api/machines/a/unlock", '{{"confirm":true}}', "text/plain");
  const fd = new FormData();
  fd.append("laser", "a");
  fd.append("files", new Blob([{job}], {{type: "text/plain"}}), "evil.gcode");
  out.upload = await nc("/api/jobs", fd);
  out.read_state = await fetch(B + "/api/state").then((r) => r.text(), (e) => "blocked: " + e);
  out.with_header = await fetch(B + "/api/machines/a/jog", {{method: "POST", headers: {{"X-SFS-Token": "guess",
    "Content-Type": "application/json"}}, body: '{{"confirm":true,"dx":10}}'}}).then((r) => r.status, (e) => "blocked: " + e);
  out.page = await fetch(B + "/").then((r) => r.text(), (e) => "blocked: " + e);
  document.getElementById("f").submit();
  await new Promise((r) => setTimeout(r, 1500));
  document.getElementById("out").textContent = JSON.stringify(out);
}}
run();
</script>"""

pytestmark = pytest.mark.browser  # Chromium drives the page (CI runs it; locally -m browser)


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture
def attacker(tmp_path):
    """Another origin on this PC: a plain web server on another port, serving ``attack.html``."""
    site = tmp_path / "site"
    site.mkdir()
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(_Quiet, directory=str(site)))
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    yield site, f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()


def _attack(driver, site, origin, console):
    payload = json.dumps("\n".join(job(3)) + "\n")
    (site / "attack.html").write_text(ATTACK.format(base=console.base, job=payload))
    driver.get(f"{origin}/attack.html")
    from selenium.webdriver.common.by import By

    eventually(lambda: driver.find_element(By.ID, "out").text.strip() != "", 30, "the attack page done")
    return json.loads(driver.find_element(By.ID, "out").text)


def test_a_page_from_another_origin_moves_nothing_and_reads_nothing(tmp_path, attacker):
    site, origin = attacker
    console = ConsoleServer(tmp_path / "q.db", {"a": SIM})
    driver = webdriver(tmp_path / "profile")
    try:
        sim = console.lasers["a"].sim.sim
        eventually(lambda: console.get("/api/state").json()["machines"][0]["state"] == "Idle", what="the laser idle")
        lines_before = sim.lines_received
        got = _attack(driver, site, origin, console)
        assert sim.position() == (0.0, 0.0) and sim.laser == [] and not sim.laser_on  # nothing moved or fired
        assert sim.settings[32] == 1 and sim.state == "Idle"  # laser mode still on, no alarm cleared
        assert sim.lines_received == lines_before  # not one line reached the controller
        state = console.get("/api/state").json()
        assert state["queue"] == [] and state["history"] == []  # no job was added
        assert state["machines"][0]["held"] == ""  # the <img> STOP was refused too
        assert got["read_state"].startswith("blocked") and got["page"].startswith("blocked")  # nothing read
        assert got["with_header"].startswith("blocked")  # the preflight a custom header needs is never granted
        refused = [p for p, _ in console.refused]
        for path in ("/api/machines/a/jog", "/api/machines/a/console", "/api/machines/a/unlock", "/api/jobs",
                     "/api/jobs/1", "/api/state", "/api/machines/a/stop"):
            assert path in refused, (path, console.refused)
        assert all("another" in why or "token" in why for _, why in console.refused)
    finally:
        driver.quit()
        console.close()


def test_the_same_page_drives_a_console_without_its_guard(tmp_path, attacker):
    """The control: with the guard taken off, the attack page jogs the laser and queues a
    job that runs. (The token, the origin checks and the content types are what stop it.)"""
    site, origin = attacker
    console = ConsoleServer(tmp_path / "q.db", {"a": SIM},
                            app=lambda lasers, db, token, on_refused, closing: console_routes(lasers, db, token,
                                                                                              closing))
    driver = webdriver(tmp_path / "profile")
    try:
        sim = console.lasers["a"].sim.sim
        eventually(lambda: console.lasers["a"].view.state == "Idle", what="the laser idle")
        got = _attack(driver, site, origin, console)
        assert got["jog"] == "sent (opaque)"
        assert sim.settings[32] == 0  # the page turned laser mode off
        eventually(lambda: sim.blocks_done > 0, what="the unguarded laser moved")  # (G28 took it back home)
    finally:
        driver.quit()
        console.close()


def test_a_rebound_host_name_is_refused(tmp_path):
    """DNS rebinding: ``evil.example`` resolves to this PC, so the browser takes a script
    there and the console as one origin. The console answers no foreign host name."""
    console = ConsoleServer(tmp_path / "q.db", {"a": SIM})
    driver = webdriver(tmp_path / "profile", extra=["--host-resolver-rules=MAP evil.example 127.0.0.1"])
    try:
        sim = console.lasers["a"].sim.sim
        driver.get(f"http://evil.example:{console.port}/")
        assert "does not answer to the host name 'evil.example'" in driver.page_source
        got = driver.execute_async_script("""
            const done = arguments[arguments.length - 1], out = {};
            const txt = (r) => r.status + " " + r.headers.get("content-type");
            (async () => {
              out.state = await fetch("/api/state").then(txt);
              out.page = await fetch("/?token=x").then(txt);
              out.jog = await fetch("/api/machines/a/jog", {method: "POST", headers: {"Content-Type":
                "application/json", "X-SFS-Token": "guess"}, body: '{"confirm":true,"dx":100}'}).then(txt);
              done(out);
            })();""")
        assert all(v.startswith("421 ") for v in got.values()), got
        assert sim.position() == (0.0, 0.0)
        # and from the shell: any Host header but this server's own names is refused
        r = httpx.get(f"{console.base}/api/state", headers={**console.headers(), "Host": "evil.example"})
        assert r.status_code == 421
        assert console.get("/api/state").status_code == 200
    finally:
        driver.quit()
        console.close()
