"""The daemon's HTTP face (CONTRACTS §5): REST under /api, telemetry on the WebSocket.

Handlers validate, authorise and hand the work to the control loop (`service.call`); they
never touch the driver themselves. Every refusal is a JSON body {"error": why, "field": …}
with the matching status: 401/403 token, 404 no such recording, 409 lease or state, 422 bad
value, 503 the crane or its loop is not available.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import socket
from typing import Any, Literal

from fastapi import Depends, FastAPI, Header, Request, WebSocket, WebSocketDisconnect
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse
from pydantic import ValidationError

from antiswing import __version__
from antiswing.daemon import analysis, schemas
from antiswing.daemon.lease import Auth, Lease
from antiswing.daemon.safety import StopKind
from antiswing.daemon.service import CraneService
from antiswing.daemon.telemetry import encode
from antiswing.errors import (AuthenticationError, ConfigError, ConflictError, DriverError,
                              ForbiddenError, IdentificationError, InfeasibleError, InputError,
                              RecordingError, SafetyError, UnavailableError)

_STATUS = ((ForbiddenError, 403), (AuthenticationError, 401), (ConflictError, 409),
           (SafetyError, 409), (InfeasibleError, 422), (InputError, 422), (ConfigError, 422),
           (IdentificationError, 422), (RecordingError, 422), (FileNotFoundError, 404),
           (DriverError, 503), (UnavailableError, 503))


def _refusal(status: int, error: str, field: str | None = None, **extra) -> JSONResponse:
    headers = {"WWW-Authenticate": "Bearer"} if status == 401 else None
    return JSONResponse({"error": error, "field": field, **extra}, status, headers=headers)


def _field_of(message: str) -> str | None:
    """The field a message starts with ('x_m: …'), when it names one."""
    head, sep, _ = message.partition(":")
    plain = head.replace("_", "").replace(".", "").replace("-", "")
    return head if sep and plain.isalnum() else None


def _is_loopback(host: str | None) -> bool:
    try:
        return host is not None and ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host in ("localhost", "testclient")


def create_app(service: CraneService, token: str, lifespan=None) -> FastAPI:
    auth, lease = Auth(token), Lease()
    app = FastAPI(title="antiswing daemon", version=__version__, lifespan=lifespan,
                  description="Tower-crane control daemon (Omar & Nayfeh 2005).")
    app.state.service, app.state.lease = service, lease
    _error_handlers(app)
    operator, reader = _guards(auth, lease)
    _state_routes(app, service, auth, lease, operator, reader)
    _motion_routes(app, service, operator, reader)
    _recording_routes(app, service, operator, reader)
    _analysis_routes(app, service, auth, reader)
    _telemetry_route(app, service, auth)
    return app


def _error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, exc: RequestValidationError):
        errors = exc.errors()
        first = errors[0] if errors else {"loc": (), "msg": "invalid request"}
        field = _field_path(first)
        detail = [{"field": _field_path(e) or "body", "message": e.get("msg")} for e in errors]
        return _refusal(422, f"{field or 'body'}: {first.get('msg')}", field, detail=detail)

    for error_type, status in _STATUS:
        def handler(request: Request, exc: Exception, status=status):
            message = str(exc.args[0]) if isinstance(exc, FileNotFoundError) and exc.args \
                else str(exc)
            return _refusal(status, message, _field_of(message))
        app.add_exception_handler(error_type, handler)


# pydantic names the member of a union it tried (`params.kp.float`): not part of the field
_UNION_BRANCHES = {"float", "int", "str", "bool", "none", "list", "dict"}


def _field_path(error: dict) -> str | None:
    """The offending field as the client wrote it: `params.kp`, or None for the body itself
    (a body that is not JSON has no field)."""
    if error.get("type") == "json_invalid":
        return None
    parts = [str(p) for p in error.get("loc", ()) if p != "body"]
    parts = [p for p in parts if p not in _UNION_BRANCHES and "[" not in p]
    return ".".join(parts) or None


def _guards(auth: Auth, lease: Lease):
    """The two dependencies: `operator` for commands, `reader` for reading."""

    def operator(authorization: str | None = Header(None),
                 x_lease: str | None = Header(None)) -> None:
        """Motion and configuration commands: the token, and the lease when one is held."""
        auth.check(authorization)
        lease.check(x_lease)

    def reader(request: Request, authorization: str | None = Header(None)) -> None:
        """Reading needs no token from loopback (CONTRACTS §5); from elsewhere it does."""
        if not _is_loopback(request.client.host if request.client else None):
            auth.check(authorization)

    return operator, reader


def _state_routes(app: FastAPI, service: CraneService, auth: Auth, lease: Lease, operator,
                  reader) -> None:
    @app.get("/api/status", dependencies=[Depends(reader)])
    async def status() -> dict[str, Any]:
        return {**service.status(), "lease": lease.describe(), "version": __version__}

    @app.get("/api/config", dependencies=[Depends(reader)])
    async def config() -> dict[str, Any]:
        return service.config.to_dict()

    @app.post("/api/loop/reset-stats", dependencies=[Depends(operator)])
    async def reset_stats() -> dict[str, Any]:
        """Start the loop's timing statistics afresh (before a measurement)."""
        service.loop.reset_stats()
        return service.loop.stats()

    @app.post("/api/lease")
    async def take_lease(body: schemas.LeaseBody, authorization: str | None = Header(None),
                         x_lease: str | None = Header(None)) -> dict[str, Any]:
        auth.check(authorization)
        lease_id = lease.acquire(body.client, body.ttl_s, x_lease)
        return {"lease": lease_id, **lease.describe()}

    @app.delete("/api/lease")
    async def release_lease(authorization: str | None = Header(None),
                            x_lease: str | None = Header(None)) -> dict[str, Any]:
        auth.check(authorization)
        lease.release(x_lease)
        return lease.describe()


def _motion_routes(app: FastAPI, service: CraneService, operator, reader) -> None:
    @app.post("/api/estop", openapi_extra={"requestBody": {"required": False, "content": {
        "application/json": {"schema": schemas.StopBody.model_json_schema()}}}})
    async def estop(request: Request) -> dict[str, Any]:
        """Always accepted: no token, no lease (anyone who sees danger may stop the crane),
        and a body that cannot be read still stops it, as an emergency stop."""
        raw, note = await request.body(), None
        try:
            body = schemas.StopBody.model_validate_json(raw) if raw.strip() \
                else schemas.StopBody()
        except ValidationError as exc:
            body = schemas.StopBody(reason="e-stop with an unreadable body")
            note = f"body ignored: {exc.errors()[0]['msg']}"
        service.stop_now(StopKind(body.kind), body.reason)
        return {**service.safety.describe(), "note": note}

    @app.post("/api/reset", dependencies=[Depends(operator)])
    async def reset() -> dict[str, Any]:
        return await service.call(service.cmd_reset)

    @app.post("/api/driver/enable", dependencies=[Depends(operator)])
    async def enable() -> dict[str, Any]:
        return await service.call(service.cmd_enable)

    @app.post("/api/driver/disable", dependencies=[Depends(operator)])
    async def disable() -> dict[str, Any]:
        return await service.call(service.cmd_disable)

    @app.post("/api/maneuver", dependencies=[Depends(operator)])
    async def maneuver(body: schemas.ManeuverBody) -> dict[str, Any]:
        return await service.call(service.cmd_maneuver, body.model_dump())

    @app.post("/api/identify", dependencies=[Depends(operator)])
    async def identify(body: schemas.IdentifyBody) -> dict[str, Any]:
        return await service.call(service.cmd_identify, body.model_dump())

    @app.post("/api/jog", dependencies=[Depends(operator)])
    async def jog(body: schemas.JogBody) -> dict[str, Any]:
        return await service.call(service.cmd_jog, body.x_dot, body.gamma_dot, body.hold_s)

    @app.get("/api/controller", dependencies=[Depends(reader)])
    async def get_controller() -> dict[str, Any]:
        return service.describe_controller()

    @app.put("/api/controller", dependencies=[Depends(operator)])
    async def set_controller(body: schemas.ControllerBody) -> dict[str, Any]:
        # designed in a worker process: a delay or fuzzy design in a thread stalls the tick
        controller = await service.design_controller(body.name, body.params)
        return await service.call(service.cmd_controller, body.name, body.params, controller)

    @app.put("/api/crane", dependencies=[Depends(operator)])
    async def set_crane(body: schemas.CraneBody) -> dict[str, Any]:
        changes = body.model_dump(exclude_none=True)
        if not changes:
            raise InputError("body: give cable_length_m and/or load_mass_kg")
        config = service.config.replace_crane(**changes)
        # refused before seconds of design when the crane moves; checked again when applied
        await service.call(service.check_crane_change)
        controller = await service.design_controller(service.controller_name,
                                                     service.controller_params, config)
        return await service.call(service.cmd_crane, config, controller)


def _recording_routes(app: FastAPI, service: CraneService, operator, reader) -> None:
    @app.get("/api/recordings", dependencies=[Depends(reader)])
    async def list_recordings() -> list[dict[str, Any]]:
        return service.recorder.list()

    @app.post("/api/recordings", dependencies=[Depends(operator)])
    async def start_recording(body: schemas.RecordBody | None = None) -> dict[str, Any]:
        body = body or schemas.RecordBody()
        return await service.call(service.cmd_record_start, body.name, body.notes)

    @app.post("/api/recordings/stop", dependencies=[Depends(operator)])
    async def stop_recording() -> dict[str, Any]:
        return await service.call(service.cmd_record_stop)

    @app.get("/api/recordings/{name}", dependencies=[Depends(reader)],
             response_class=FileResponse)
    async def download(name: str):
        return FileResponse(service.recorder.path_of(name), media_type="text/csv")

    @app.get("/api/recordings/{name}/sidecar", dependencies=[Depends(reader)])
    async def sidecar(name: str) -> dict[str, Any]:
        return service.recorder.sidecar(name)

    @app.delete("/api/recordings/{name}", dependencies=[Depends(operator)])
    async def delete(name: str) -> dict[str, Any]:
        await asyncio.to_thread(service.recorder.delete, name)
        return {"deleted": name}


def _analysis_routes(app: FastAPI, service: CraneService, auth: Auth, reader) -> None:
    """The model workbench on stored recordings. They move nothing, so no lease; but they cost
    seconds of a worker process, so they need the token."""

    def finished(name: str, authorization: str | None):
        auth.check(authorization)
        if name == service.recorder.active:
            raise ConflictError(f"recording {name!r} is still being written")
        return service.recorder.path_of(name)

    @app.post("/api/recordings/{name}/model/{action}")
    async def model(name: str, action: Literal["compare", "diagnose", "fit"], request: Request,
                    body: schemas.WorkbenchBody | None = None,
                    authorization: str | None = Header(None)) -> dict[str, Any]:
        body = body or schemas.WorkbenchBody()
        path = finished(name, authorization)
        return await analysis.workbench(action, path, body.model, body.horizon_s,
                                        gone=request.is_disconnected)

    @app.post("/api/recordings/{name}/friction")
    async def friction(name: str, request: Request, body: schemas.FrictionBody | None = None,
                       authorization: str | None = Header(None)) -> dict[str, Any]:
        body = body or schemas.FrictionBody()
        path = finished(name, authorization)
        return await analysis.friction(path, body.axis, body.zero_band,
                                       gone=request.is_disconnected)

    @app.get("/api/effects", dependencies=[Depends(reader)])
    async def effects() -> dict[str, Any]:
        return await analysis.effects()


def _telemetry_route(app: FastAPI, service: CraneService, auth: Auth) -> None:
    @app.websocket("/api/telemetry")
    async def telemetry(ws: WebSocket, rate: float | None = None, format: str = "json",
                        queue: int = 200, token: str | None = None):
        """Every tick's frame (or every n-th: ?rate=HZ), JSON or ?format=msgpack. A client that
        falls behind more than ?queue frames loses the oldest and gets {"dropped": total}."""
        try:
            if not _is_loopback(ws.client.host if ws.client else None):
                auth.check(f"Bearer {token}" if token else ws.headers.get("authorization"))
            if not 1 <= queue <= 100_000:
                raise ValueError(f"queue must be in [1, 100000], got {queue}")
            sub = service.telemetry.subscribe(rate, format, queue)
        except (ValueError, AuthenticationError) as exc:
            await ws.close(code=1008, reason=str(exc)[:120])
            return
        await ws.accept()
        _small_send_buffers(ws)
        sender = asyncio.create_task(_send_frames(ws, sub))
        try:
            while True:
                await ws.receive_text()   # clients say nothing; this notices when they leave
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            service.telemetry.unsubscribe(sub)
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await sender


SEND_BUFFER_BYTES = 16384


def _small_send_buffers(ws: WebSocket) -> None:
    """Keep a stalled client's backlog in its bounded frame queue, not in socket buffers.

    Linux grows a loopback socket's send buffer to megabytes, minutes of telemetry: a client
    that stalls would get stale frames, and never a drop count. ASGI does not expose the
    transport, so it is reached through uvicorn's protocol object when it is there; without it
    the daemon still works, only with the kernel's (larger) buffering.
    """
    protocol = getattr(getattr(ws, "_receive", None), "__self__", None)
    transport = getattr(protocol, "transport", None)
    if transport is None:
        return
    transport.set_write_buffer_limits(high=SEND_BUFFER_BYTES)
    sock = transport.get_extra_info("socket")
    if sock is not None:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER_BYTES)


async def _send_frames(ws: WebSocket, sub) -> None:
    send = ws.send_bytes if sub.fmt == "msgpack" else ws.send_text
    while True:
        batch = await sub.next_batch()
        if sub.dropped != sub.reported_dropped:
            sub.reported_dropped = sub.dropped
            await send(encode({"dropped": sub.dropped}, sub.fmt))
        for data in batch:
            await send(data)
            sub.sent += 1

