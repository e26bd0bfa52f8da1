"""The shop console: a small JSON API, live events and one page, on Starlette (ASGI).

The page and its script ship in the package (``sfs_cam/console/``) and need nothing from
the internet. Who may use it is decided in front of the app (:mod:`.console_guard`): the
token on every API call, this server's own origin and host names only. Uploads are
counted as they arrive, read as G-code with the laser's machine profile, and their
drawing, bed check and estimate computed once, before they are stored in the queue; no
name from a request reaches the filesystem (the queue stores content, not paths).
"""

from __future__ import annotations

import asyncio
import html
import json
import re
import threading
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from starlette.applications import Starlette
from starlette.datastructures import UploadFile
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import JSONResponse, Response, StreamingResponse
from starlette.routing import Route

from .console_guard import BodyTooLarge, ConsoleGuard, allowed_hosts
from .lasers import Laser

if TYPE_CHECKING:
    from drivers.gcode_lines import Program

__all__ = ["MAX_UPLOAD", "MAX_FILES", "console_app", "console_routes"]

MAX_UPLOAD = 20 * 1024 * 1024  #: bytes per upload request, all its files together
MAX_FILES = 64  #: files per upload
_ASSETS = {"console.js": "text/javascript", "console.css": "text/css"}
_DONE = ("done", "failed", "cancelled")
_GCODE = (".gcode", ".nc", ".gc")


class _Refused(Exception):
    def __init__(self, status: int, reason: str):
        super().__init__(reason)
        self.status, self.reason = status, reason


def _asset(name: str) -> str:
    return resources.files("sfs_cam").joinpath("console", name).read_text(encoding="utf-8")


def console_app(lasers: dict[str, Laser], db: Path, token: str, hosts: frozenset[str] | None = None,
                on_refused: Callable[[str, str], None] | None = None,
                closing: threading.Event | None = None) -> ConsoleGuard:
    """The console for ``lasers`` over the queue at ``db``, behind its guard: ``token`` (always
    one), the ``hosts`` it answers to (default: loopback names), ``on_refused`` (path, reason)
    for every request the guard refuses; ``closing``, once set, ends the event streams."""
    return ConsoleGuard(console_routes(lasers, db, token, closing), token, hosts or allowed_hosts("127.0.0.1"),
                        MAX_UPLOAD, on_refused)


def console_routes(lasers: dict[str, Laser], db: Path, token: str,
                   closing: threading.Event | None = None) -> Starlette:
    """The console's page and API with no guard in front (:func:`console_app` adds it)."""
    from drivers.shop.queue import JobQueue
    from sfs_base.errors import SfsCamError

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

    page = _asset("index.html").replace(
        '<meta charset="utf-8">', f'<meta charset="utf-8">\n<meta name="sfs-token" content="{html.escape(token)}">', 1)

    async def index(request: Request) -> Response:
        return Response(page, media_type="text/html", headers={"Cache-Control": "no-store"})

    async def asset(request: Request) -> Response:
        name = request.path_params["name"]
        if name not in _ASSETS:
            return Response("not found", status_code=404)
        return Response(_asset(name), media_type=_ASSETS[name])

    async def api_state(request: Request) -> Response:
        return JSONResponse(await asyncio.to_thread(state))

    closing = closing or threading.Event()
    checking = asyncio.Semaphore(1)

    async def events(request: Request) -> Response:
        async def stream():
            last = None
            while not closing.is_set() and not await request.is_disconnected():
                now = json.dumps(await asyncio.to_thread(state))
                if now != last:
                    yield f"data: {now}\n\n"
                    last = now
                else:
                    yield ": alive\n\n"
                await asyncio.sleep(0.25)
        return StreamingResponse(stream(), media_type="text/event-stream", headers={"Cache-Control": "no-store"})

    def _profile_for(q: JobQueue, jid: int) -> Any:
        by_key = {lz.key: lz for lz in lasers.values()}
        rec = q.get(jid)
        lz = by_key.get(rec.port)
        if lz is None:
            from profiles import load_machine

            return load_machine(rec.machine or "grbl-1.1-laser")
        return lz.profile

    async def job_detail(request: Request) -> Response:
        jid = int(request.path_params["jid"])

        def read() -> str:
            from .job_details import stored_details

            q = queue()
            try:
                rec = q.get(jid)
                d = stored_details(q, jid, _profile_for(q, jid))  # stored JSON text, served as it is
                return d[:-1] + f', "job": {json.dumps(vars(rec))}, "events": {json.dumps(q.events(jid))}}}'
            finally:
                q.close()
        return Response(await asyncio.to_thread(read), media_type="application/json")

    async def upload(request: Request) -> Response:
        try:
            form = await request.form(max_files=MAX_FILES, max_fields=8, max_part_size=MAX_UPLOAD)
        except HTTPException as exc:  # multipart's own: too many files, a broken body
            raise _Refused(400, f"the upload cannot be read: {exc.detail}") from None
        try:
            lz = laser(str(form.get("laser", "")))
            start = str(form.get("start", "")) == "1"  # else each job waits for the operator's Start
            files = [f for f in form.getlist("files") if isinstance(f, UploadFile)]
            if not files:
                raise _Refused(400, "no files: upload a .gcode file or a job folder's files")
            names = [_safe_name(f.filename or "job.gcode") for f in files]
            for n in names:
                if not n.lower().endswith((*_GCODE, ".json")):
                    raise _Refused(400, f"{n}: not a job file (.gcode, .nc, .gc, or a .json sidecar)")
                if names.count(n) > 1:
                    raise _Refused(400, f"{n} is given twice in one upload")
            texts = {n: await f.read() for n, f in zip(names, files)}
        finally:
            await form.close()
        added = await _add_jobs(lz, texts, start)
        return JSONResponse({"added": added})

    async def _add_jobs(lz: Laser, texts: dict[str, bytes], start: bool) -> list[int]:
        from .job_details import checked_job, checker

        gcode = {n: t for n, t in texts.items() if n.lower().endswith(_GCODE)}
        if not gcode:
            raise _Refused(400, "no G-code among the files (.gcode, .nc or .gc)")
        sidecars = {n: t for n, t in texts.items() if n.lower().endswith(".json")}
        checked: list[tuple[str, list[str], Program, str]] = []
        loop = asyncio.get_running_loop()
        for name, data in sorted(gcode.items()):
            side = sidecars.get(name.rsplit(".", 1)[0] + ".json")
            if side is not None:  # nest's sidecar names the machine the job was made for
                try:
                    made_for = json.loads(side.decode("utf-8")).get("machine")
                except (ValueError, AttributeError):
                    raise _Refused(400, f"{name}: its .json sidecar cannot be read") from None
                if isinstance(made_for, str) and made_for != lz.profile.name:
                    raise _Refused(400, f"{name} was made for {made_for}; laser {lz.name} is {lz.profile.name}")
            async with checking:  # one upload at a time, in its own process: the lasers' threads keep the GIL
                verdict = await loop.run_in_executor(checker(), checked_job, name, data, lz.profile.name)
            if len(verdict) == 2:  # ("refused", why)
                raise _Refused(400, verdict[1])
            checked.append((name, verdict[1], verdict[2], verdict[3]))

        def store() -> list[int]:
            q = queue()
            try:
                ids = []
                for name, lines, program, details in checked:
                    jid = q.add("\n".join(lines) + "\n", name, lz.key, lz.profile.name, "", lines=len(program),
                                details=details, wait_for_start=not start)
                    lz.keep_program(jid, program)  # before the worker can see the job: it is read once
                    ids.append(jid)
                return ids
            finally:
                q.close()
        return await asyncio.to_thread(store)

    async def body_of(request: Request) -> dict[str, Any]:
        raw = await request.body()
        if not raw:
            return {}
        try:
            body = json.loads(raw)
        except ValueError:
            raise _Refused(400, "the body is not JSON") from None
        if not isinstance(body, dict):
            raise _Refused(400, "the body must be a JSON object")
        return body

    async def job_action(request: Request) -> Response:
        jid, action = int(request.path_params["jid"]), request.path_params["action"]
        if action not in ("pause", "resume", "cancel", "retry", "up", "down"):
            raise _Refused(404, f"no job action {action!r}")
        await body_of(request)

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
        body = await body_of(request)
        if action == "stop":  # never waits for the port: answered at once in every state
            return JSONResponse({"result": lz.stop()})
        if action == "release":
            return JSONResponse({"result": f"the queue of {lz.name} is released" if lz.release() else
                                 f"the queue of {lz.name} was not held"})
        if action == "dismiss":
            lz.dismiss(int(body.get("notice", 0)))
            return JSONResponse({"result": "dismissed"})
        confirmed = body.get("confirm") is True
        if action in ("home", "unlock", "jog", "frame", "origin") and not confirmed:
            raise _Refused(428, f"{action} moves the machine, clears an alarm or places the jobs: it needs "
                                "confirm: true")
        if action == "home":
            fn = lambda m: f"homed: {m.home().state}"
        elif action == "unlock":
            fn = lambda m: m.unlock()
        elif action == "jog":
            dx, dy, feed = float(body.get("dx", 0)), float(body.get("dy", 0)), float(body.get("feed", 1000))
            fn = lambda m: f"jogging to X{m.jog(dx, dy, feed).pos[0]:.2f}"
        elif action == "origin":  # the work origin at the head: the sheet's corner, jogged to
            def fn(m: Any) -> str:
                from drivers.program_state import origin_text

                here = m.parser_state(m.status()[0]).pos
                done = m.set_origin(*here)
                lz.view.origin = done.work_offset
                return f"{origin_text(done)}: jobs are cut from there"
        elif action == "frame":
            jid = int(body.get("job", 0))
            box = await asyncio.to_thread(_job_box, queue, jid, _profile_for)
            fn = lambda m: _frame(m, box)
        elif action == "console":
            line = str(body.get("line", ""))[:100]
            if line.strip() in ("?", "!", "~"):
                if line.strip() == "~" and not confirmed:
                    raise _Refused(428, "~ resumes the motion held (cycle start): it needs confirmation")
                fn = lambda m: m.realtime(line.strip())
            else:
                fn = lambda m: "\n".join(m.console_line(line, confirmed))
        else:
            raise _Refused(404, f"no machine action {action!r}")
        return JSONResponse({"result": await asyncio.to_thread(lz.command, fn)})

    async def refused(request: Request, exc: Exception) -> Response:
        assert isinstance(exc, _Refused)
        return JSONResponse({"error": exc.reason}, status_code=exc.status)

    async def needs_confirmation(request: Request, exc: Exception) -> Response:
        return JSONResponse({"error": str(exc), "confirm": True}, status_code=428)

    async def project_error(request: Request, exc: Exception) -> Response:
        return JSONResponse({"error": str(exc)}, status_code=409)

    async def bad_request(request: Request, exc: Exception) -> Response:
        return JSONResponse({"error": f"bad request: {exc}"}, status_code=400)

    async def too_large(request: Request, exc: Exception) -> Response:
        return JSONResponse({"error": str(exc)}, status_code=413)

    from drivers.grbl.session import NeedsConfirmation

    routes = [Route("/", index), Route("/static/{name}", asset), Route("/api/state", api_state),
              Route("/api/events", events), Route("/api/jobs", upload, methods=["POST"]),
              Route("/api/jobs/{jid:int}", job_detail), Route("/api/jobs/{jid:int}/{action}", job_action,
                                                             methods=["POST"]),
              Route("/api/machines/{name}/{action}", machine_action, methods=["POST"])]
    app = Starlette(routes=routes, exception_handlers={
        _Refused: refused, NeedsConfirmation: needs_confirmation, BodyTooLarge: too_large,
        SfsCamError: project_error, ValueError: bad_request, KeyError: bad_request})
    return app


def _safe_name(name: str) -> str:
    """A display name only: the last path part, plain characters."""
    base = re.split(r"[\\/]", name)[-1]
    return re.sub(r"[^A-Za-z0-9._ -]", "_", base)[:80] or "job.gcode"


def _job_box(queue: Any, jid: int, profile_for: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    from .job_details import stored_details

    q = queue()
    try:
        box = json.loads(stored_details(q, jid, profile_for(q, jid)))["cut_box"]
    finally:
        q.close()
    if box is None:
        raise _Refused(400, f"job {jid} cuts nothing: no frame")
    return (box[0][0], box[0][1]), (box[1][0], box[1][1])


def _frame(m: Any, box: tuple[tuple[float, float], tuple[float, float]]) -> str:
    (x0, y0), (x1, y1) = box
    m.console_line("G21G90", True)
    m.console_line("M5S0", True)
    for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)):
        m.console_line(f"G0X{x:.3f}Y{y:.3f}", True)  # work coordinates, as the job will cut
    return f"framed X {x0:.1f}..{x1:.1f} Y {y0:.1f}..{y1:.1f} mm with the laser off"
