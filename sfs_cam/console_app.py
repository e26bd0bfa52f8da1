"""The shop console: a small JSON API, live events and one page, on Starlette (ASGI).

The page and its script ship in the package (``sfs_cam/console/``) and need nothing from
the internet. Every ``/api`` request and the event stream carry the server's token when
it has one (``Authorization: Bearer T`` or ``?token=T``). Uploads are limited in size and
read as G-code with the laser's machine profile before they are stored in the queue;
no name from a request reaches the filesystem (the queue stores content, not paths).
"""

from __future__ import annotations

import asyncio
import hmac
import json
import re
from importlib import resources
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.middleware.base import BaseHTTPMiddleware
from starlette.requests import Request
from starlette.responses import JSONResponse, Response, StreamingResponse
from starlette.routing import Route

from .lasers import Laser

__all__ = ["MAX_UPLOAD", "console_app"]

MAX_UPLOAD = 20 * 1024 * 1024  #: bytes per upload
_ASSETS = {"console.js": "text/javascript", "console.css": "text/css"}
_DONE = ("done", "failed", "cancelled")


class _Refused(Exception):
    def __init__(self, status: int, reason: str):
        super().__init__(reason)
        self.status, self.reason = status, reason


def _asset(name: str) -> str:
    return resources.files("sfs_cam").joinpath("console", name).read_text(encoding="utf-8")


def console_app(lasers: dict[str, Laser], db: Path, token: str | None = None) -> Starlette:
    """The app for ``lasers`` over the queue at ``db``; ``token`` guards the API."""
    from drivers.jobqueue import JobQueue

    def queue() -> JobQueue:
        return JobQueue(db)

    def laser(name: str) -> Laser:
        if name not in lasers:
            raise _Refused(404, f"no laser named {name!r} (lasers: {', '.join(lasers)})")
        return lasers[name]

    def jobs_json(q: JobQueue) -> dict[str, Any]:
        by_key = {lz.key: n for n, lz in lasers.items()}
        rows = [{**vars(r), "laser": by_key.get(r.port, r.port)} for r in q.list()]
        return {"queue": [r for r in rows if r["state"] not in _DONE],
                "history": [r for r in rows if r["state"] in _DONE][-50:]}

    def state() -> dict[str, Any]:
        q = queue()
        try:
            return {"machines": [lz.view.to_json() for lz in lasers.values()], **jobs_json(q)}
        finally:
            q.close()

    async def index(request: Request) -> Response:
        return Response(_asset("index.html"), media_type="text/html")

    async def asset(request: Request) -> Response:
        name = request.path_params["name"]
        if name not in _ASSETS:
            return Response("not found", status_code=404)
        return Response(_asset(name), media_type=_ASSETS[name])

    async def api_state(request: Request) -> Response:
        return JSONResponse(await asyncio.to_thread(state))

    async def events(request: Request) -> Response:
        async def stream():
            last = None
            while not await request.is_disconnected():
                now = json.dumps(await asyncio.to_thread(state))
                if now != last:
                    yield f"data: {now}\n\n"
                    last = now
                else:
                    yield ": alive\n\n"
                await asyncio.sleep(0.25)
        return StreamingResponse(stream(), media_type="text/event-stream", headers={"Cache-Control": "no-store"})

    async def job_detail(request: Request) -> Response:
        jid = int(request.path_params["jid"])

        def read() -> dict[str, Any]:
            q = queue()
            try:
                rec = q.get(jid)
                return {"job": vars(rec), "events": q.events(jid), "path": _path(q.gcode(jid))}
            finally:
                q.close()
        return JSONResponse(await asyncio.to_thread(read))

    async def upload(request: Request) -> Response:
        if int(request.headers.get("content-length", "0")) > MAX_UPLOAD:
            raise _Refused(413, f"upload larger than {MAX_UPLOAD // (1024 * 1024)} MB")
        form = await request.form(max_files=200, max_fields=20, max_part_size=MAX_UPLOAD)
        lz = laser(str(form.get("laser", "")))
        files = [f for f in form.getlist("files") if hasattr(f, "read")]
        if not files:
            raise _Refused(400, "no files: upload a .gcode file or a job folder's files")
        texts: dict[str, bytes] = {}
        for f in files:
            data = await f.read(MAX_UPLOAD + 1)
            if len(data) > MAX_UPLOAD:
                raise _Refused(413, f"{f.filename}: larger than {MAX_UPLOAD // (1024 * 1024)} MB")
            texts[_safe_name(f.filename or "job.gcode")] = data
        added = await asyncio.to_thread(_add_jobs, lz, texts)
        return JSONResponse({"added": added})

    def _add_jobs(lz: Laser, texts: dict[str, bytes]) -> list[int]:
        from drivers.gcode_lines import read_program, split_program

        from .jobfile import check_bed

        gcode = {n: t for n, t in texts.items() if n.lower().endswith((".gcode", ".nc", ".gc"))}
        if not gcode:
            raise _Refused(400, "no G-code among the files (.gcode, .nc or .gc)")
        sidecars = {n: t for n, t in texts.items() if n.lower().endswith(".json")}
        checked = []
        for name, data in sorted(gcode.items()):
            side = sidecars.get(name.rsplit(".", 1)[0] + ".json")
            if side is not None:  # nest's sidecar names the machine the job was made for
                try:
                    made_for = json.loads(side.decode("utf-8")).get("machine")
                except (ValueError, AttributeError):
                    raise _Refused(400, f"{name}: its .json sidecar cannot be read") from None
                if isinstance(made_for, str) and made_for != lz.profile.name:
                    raise _Refused(400, f"{name} was made for {made_for}; laser {lz.name} is {lz.profile.name}")
            try:
                lines = split_program(data.decode("latin-1"))
                program = read_program(lines, lz.profile.line_length, lz.profile.rx_buffer, name)
                check_bed(program, lz.profile, name)
            except ValueError as exc:
                raise _Refused(400, str(exc)) from None
            checked.append((name, lines, program))
        q = queue()
        try:
            return [q.add("\n".join(lines) + "\n", name, lz.key, lz.profile.name, "", lines=len(program))
                    for name, lines, program in checked]
        finally:
            q.close()

    async def job_action(request: Request) -> Response:
        jid, action = int(request.path_params["jid"]), request.path_params["action"]
        if action not in ("pause", "resume", "cancel", "retry", "up", "down"):
            raise _Refused(404, f"no job action {action!r}")

        def act() -> str:
            q = queue()
            try:
                getattr(q, action)(jid)
                return q.get(jid).state
            finally:
                q.close()
        return JSONResponse({"job": jid, "state": await asyncio.to_thread(act)})

    async def machine_action(request: Request) -> Response:
        lz = laser(request.path_params["name"])
        action = request.path_params["action"]
        body = await request.json() if int(request.headers.get("content-length", "0") or 0) else {}
        if action == "stop":
            return JSONResponse({"result": await asyncio.to_thread(lz.stop)})
        if action in ("home", "unlock", "jog", "frame") and body.get("confirm") is not True:
            raise _Refused(400, f"{action} moves the machine or clears an alarm: it needs confirm: true")
        if action == "home":
            fn = lambda m: f"homed: {m.home().state}"
        elif action == "unlock":
            fn = lambda m: m.unlock()
        elif action == "jog":
            dx, dy, feed = float(body.get("dx", 0)), float(body.get("dy", 0)), float(body.get("feed", 1000))
            fn = lambda m: f"jogging to X{m.jog(dx, dy, feed).pos[0]:.2f}"
        elif action == "frame":
            box = _job_box(queue, int(body.get("job", 0)))
            fn = lambda m: _frame(m, box)
        elif action == "console":
            line = str(body.get("line", ""))[:100]
            if _moves(line) and body.get("confirm") is not True:
                raise _Refused(400, f"{line!r} moves the machine: it needs confirm: true")
            fn = lambda m: m.realtime(line) if line in ("?", "!", "~") else "\n".join(m.console_line(line))
        else:
            raise _Refused(404, f"no machine action {action!r}")
        return JSONResponse({"result": await asyncio.to_thread(lz.command, fn)})

    routes = [Route("/", index), Route("/static/{name}", asset), Route("/api/state", api_state),
              Route("/api/events", events), Route("/api/jobs", upload, methods=["POST"]),
              Route("/api/jobs/{jid:int}", job_detail), Route("/api/jobs/{jid:int}/{action}", job_action,
                                                             methods=["POST"]),
              Route("/api/machines/{name}/{action}", machine_action, methods=["POST"])]
    app = Starlette(routes=routes, middleware=[Middleware(_Guard, token=token)])
    return app


class _Guard(BaseHTTPMiddleware):
    """The token on every API call and event stream; one clear error for what is refused."""

    def __init__(self, app: Any, token: str | None):
        super().__init__(app)
        self.token = token

    async def dispatch(self, request: Request, call_next: Any) -> Response:
        from sfs.errors import SfsCamError

        if self.token and request.url.path.startswith("/api"):
            given = request.headers.get("authorization", "").removeprefix("Bearer ").strip() or \
                request.query_params.get("token", "")
            if not hmac.compare_digest(given, self.token):
                return JSONResponse({"error": "a valid token is needed (Authorization: Bearer … or ?token=…)"},
                                    status_code=401)
        try:
            return await call_next(request)
        except _Refused as exc:
            return JSONResponse({"error": exc.reason}, status_code=exc.status)
        except SfsCamError as exc:
            return JSONResponse({"error": str(exc)}, status_code=409)
        except (ValueError, KeyError) as exc:
            return JSONResponse({"error": f"bad request: {exc}"}, status_code=400)


def _moves(line: str) -> bool:
    """Whether a console line moves the machine: axis words, homing or a jog."""
    from drivers.gcode_lines import strip

    s = strip(line)
    return s.startswith(("$H", "$J")) or (not s.startswith("$") and re.search(r"[XYZ][-+.\d]", s) is not None)


def _safe_name(name: str) -> str:
    """A display name only: the last path part, plain characters."""
    base = re.split(r"[\\/]", name)[-1]
    return re.sub(r"[^A-Za-z0-9._ -]", "_", base)[:80] or "job.gcode"


def _path(text: str) -> list[list[float]]:
    """The job's moves for the live drawing: [x0, y0, x1, y1, lit, command index]."""
    from drivers.gcode_lines import Modal, read_program, split_program, words

    prog = read_program(split_program(text))
    st, out = Modal(), []
    for i, cmd in enumerate(prog.commands):
        nxt = st.apply(words(cmd) or [])
        if (nxt.x, nxt.y) != (st.x, st.y):
            lit = nxt.motion != 0 and nxt.laser in (3, 4) and nxt.s > 0
            out.append([round(st.x, 3), round(st.y, 3), round(nxt.x, 3), round(nxt.y, 3), int(lit), i])
        st = nxt
    return out


def _job_box(queue: Any, jid: int) -> tuple[tuple[float, float], tuple[float, float]]:
    from drivers.gcode_lines import read_program, split_program

    from .jobfile import cut_bounds

    q = queue()
    try:
        box = cut_bounds(read_program(split_program(q.gcode(jid))))
    finally:
        q.close()
    if box is None:
        raise _Refused(400, f"job {jid} cuts nothing: no frame")
    return box


def _frame(m: Any, box: tuple[tuple[float, float], tuple[float, float]]) -> str:
    (x0, y0), (x1, y1) = box
    m.console_line("G21G90")
    m.console_line("M5S0")
    for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)):
        m.console_line(f"G0X{x:.3f}Y{y:.3f}")
    return f"framed X {x0:.1f}..{x1:.1f} Y {y0:.1f}..{y1:.1f} mm with the laser off"
