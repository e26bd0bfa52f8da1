"""The console's guard over plain HTTP: the token on every API call (in a header), the page
behind a cookie the token sets, JSON routes that take JSON only, bodies counted as they
stream, security headers on every answer."""

import socket

import httpx
import pytest

from tests.cli.console_server import ConsoleServer

FAST = "sim://?time_scale=0.001&baud=2000000&status_mask=3"


@pytest.fixture(scope="module")
def console(tmp_path_factory):
    s = ConsoleServer(tmp_path_factory.mktemp("guard") / "q.db", {"a": FAST}, token="s3cret")
    yield s
    s.close()


def test_every_api_call_and_the_event_stream_need_the_token(console):
    base = console.base
    assert httpx.get(f"{base}/api/state").status_code == 401
    assert httpx.get(f"{base}/api/state", headers={"X-SFS-Token": "wrong"}).status_code == 401
    assert httpx.get(f"{base}/api/state", headers={"X-SFS-Token": "sécret".encode()}).status_code == 401  # no 500
    assert httpx.get(f"{base}/api/state?token=s3cret").status_code == 401  # a URL token opens the stream only
    assert httpx.post(f"{base}/api/machines/a/stop", json={}).status_code == 401
    assert httpx.get(f"{base}/api/state", headers={"Authorization": "Bearer s3cret"}).status_code == 200
    assert console.get("/api/state").status_code == 200
    assert httpx.get(f"{base}/api/events").status_code == 401
    with httpx.stream("GET", f"{base}/api/events?token=s3cret", timeout=10) as r:
        assert r.status_code == 200
        first = next(r.iter_lines())
        assert first.startswith("data: {") and '"machines"' in first


def test_the_page_is_served_to_the_token_and_then_to_its_cookie(console):
    base = console.base
    r = httpx.get(f"{base}/")
    assert r.status_code == 401 and "sfs-token" not in r.text and "sfs-cam serve" in r.text
    assert httpx.get(f"{base}/?token=guess").status_code == 401
    r = httpx.get(f"{base}/?token=s3cret")
    assert r.status_code == 303 and r.headers["location"] == "/"  # the token leaves the address bar
    cookie = r.headers["set-cookie"]
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie and "s3cret" not in cookie
    name, value = cookie.split(";")[0].split("=", 1)
    page = httpx.get(f"{base}/", cookies={name: value})
    assert page.status_code == 200 and '<meta name="sfs-token" content="s3cret">' in page.text
    assert httpx.get(f"{base}/api/state", cookies={name: value}).status_code == 401  # the cookie opens no API


def test_json_routes_take_json_only_and_refuse_other_origins(console):
    base, h = console.base, console.headers()
    r = httpx.post(f"{base}/api/machines/a/console", content=b'{"line": "$$"}', headers={**h, "Content-Type":
                                                                                        "text/plain"})
    assert r.status_code == 415 and "application/json only" in r.json()["error"]
    r = httpx.post(f"{base}/api/jobs", content=b"x", headers={**h, "Content-Type": "application/json"})
    assert r.status_code == 415
    r = console.post("/api/machines/a/console", {"line": "$$"})
    assert r.status_code == 200 and "$32=1" in r.json()["result"]
    r = httpx.post(f"{base}/api/machines/a/console", json={"line": "$$"},
                   headers={**h, "Origin": "http://127.0.0.1:1"})
    assert r.status_code == 403 and "another origin" in r.json()["error"]
    r = httpx.post(f"{base}/api/machines/a/console", json={"line": "$$"}, headers={**h, "Sec-Fetch-Site": "same-site"})
    assert r.status_code == 403
    r = httpx.post(f"{base}/api/machines/a/console", json={"line": "$$"}, headers={**h, "Origin": base})
    assert r.status_code == 200  # the page's own origin
    assert httpx.get(f"{base}/api/state", headers={**h, "Host": "evil.example:80"}).status_code == 421
    assert httpx.get(f"{base}/api/state", headers={**h, "Host": f"localhost:{console.port}"}).status_code == 200


def test_every_answer_carries_the_security_headers(console):
    for r in (httpx.get(f"{console.base}/"), console.get("/api/state"), httpx.get(f"{console.base}/api/state"),
              httpx.get(f"{console.base}/static/console.js")):
        assert "frame-ancestors 'none'" in r.headers["content-security-policy"]
        assert "script-src 'self'" in r.headers["content-security-policy"]
        assert r.headers["x-frame-options"] == "DENY" and r.headers["referrer-policy"] == "no-referrer"
        assert r.headers["x-content-type-options"] == "nosniff"


def test_an_upload_is_counted_as_it_streams(console):
    """A chunked body (no Content-Length) past the limit is refused while it arrives, and
    nothing is stored."""
    from sfs_cam.console_app import MAX_UPLOAD

    chunk = b"G0 X1 Y1\n" * 100_000  # 0.9 MB
    sent = [0]

    def body():
        yield (b"--b\r\nContent-Disposition: form-data; name=\"laser\"\r\n\r\na\r\n--b\r\n"
               b"Content-Disposition: form-data; name=\"files\"; filename=\"big.gcode\"\r\n\r\n")
        while sent[0] < 2 * MAX_UPLOAD:
            sent[0] += len(chunk)
            yield chunk

    r = httpx.post(f"{console.base}/api/jobs", content=body(), timeout=60,
                   headers={**console.headers(), "Content-Type": "multipart/form-data; boundary=b"})
    assert r.status_code == 413 and "larger than 20 MB" in r.json()["error"]
    assert console.get("/api/state").json()["queue"] == []
    # a Content-Length past the limit is refused before a byte of the body is read
    with socket.create_connection(("127.0.0.1", console.port), timeout=10) as c:
        c.sendall(f"POST /api/jobs HTTP/1.1\r\nHost: 127.0.0.1:{console.port}\r\nX-SFS-Token: s3cret\r\n"
                  f"Content-Type: multipart/form-data; boundary=b\r\nContent-Length: {MAX_UPLOAD + 1}\r\n\r\n"
                  .encode())
        assert c.recv(200).startswith(b"HTTP/1.1 413")
