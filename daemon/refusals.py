"""Every refusal of the daemon's API in one format: {"error": why, "field": what, …}.

Whatever refuses a request (a handler's exception, a body that fails its schema, FastAPI's own
404/405, a body past the size bound) answers with the matching status and a JSON body whose
`error` starts with the field when there is one and whose `field` names it (null for the body
as a whole). Error bodies are bounded (a body of many bad keys must not come back as megabytes
of complaints) and never show the server's file system: a recording is named by its name.
"""

from __future__ import annotations

import re
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException

from antiswing.daemon.schemas import printable
from antiswing.errors import (AuthenticationError, ConfigError, ConflictError, DriverError,
                              ForbiddenError, IdentificationError, InfeasibleError, InputError,
                              RecordingError, SafetyError, UnavailableError)

STATUS = ((ForbiddenError, 403), (AuthenticationError, 401), (ConflictError, 409),
          (SafetyError, 409), (InfeasibleError, 422), (InputError, 422), (ConfigError, 422),
          (IdentificationError, 422), (RecordingError, 422), (FileNotFoundError, 404),
          (DriverError, 503), (UnavailableError, 503))

MAX_MESSAGE = 300     # characters of one message
MAX_FIELD = 80        # characters of a field path (a client's key may be any length)
MAX_DETAILS = 10      # complaints listed for one body; the rest are counted


def refusal(status: int, error: str, field: str | None = None, **extra) -> JSONResponse:
    headers = {"WWW-Authenticate": "Bearer"} if status == 401 else None
    return JSONResponse({"error": _bounded(error, MAX_MESSAGE), "field": field, **extra}, status,
                        headers=headers)


def _bounded(text: str, limit: int) -> str:
    text = printable(text)
    return text if len(text) <= limit else text[:limit - 1] + "…"


def field_of(message: str) -> str | None:
    """The field a message starts with ('x_m: …'), when it names one."""
    head, sep, _ = message.partition(":")
    plain = head.replace("_", "").replace(".", "").replace("-", "")
    return head if sep and plain.isalnum() else None


# pydantic names the member of a union it tried (`params.kp.float`): not part of the field
_UNION_BRANCHES = {"float", "int", "str", "bool", "none", "list", "dict"}


def field_path(error: dict) -> str | None:
    """The offending field as the client wrote it: `params.kp`, or None for the body itself
    (a body that is not JSON has no field)."""
    if error.get("type") == "json_invalid":
        return None
    parts = [str(p) for p in error.get("loc", ()) if p != "body"]
    parts = [p for p in parts if p not in _UNION_BRANCHES and "[" not in p]
    return _bounded(".".join(parts), MAX_FIELD) or None


def validation_refusal(exc: RequestValidationError) -> JSONResponse:
    errors = exc.errors()
    first = errors[0] if errors else {"loc": (), "msg": "invalid request"}
    field = field_path(first)
    detail = [{"field": field_path(e) or "body", "message": _bounded(str(e.get("msg")), 200)}
              for e in errors[:MAX_DETAILS]]
    more = {"more_errors": len(errors) - MAX_DETAILS} if len(errors) > MAX_DETAILS else {}
    return refusal(422, f"{field or 'body'}: {first.get('msg')}", field, detail=detail, **more)


# a server directory, not the API's own routes (an error may say "POST /api/reset first")
_DIRECTORIES = re.compile(r"(?<![\w.~-])/(?!api/)(?:[^\s/'\":,()]+/)+")


def public(message: str, data_dir: Path) -> str:
    """`message` without the server's paths: a recording of the data directory is named by its
    name, any other file by its base name."""
    for root in {str(data_dir), str(data_dir.resolve())}:
        message = re.sub(re.escape(root) + r"/([A-Za-z0-9][\w.-]*?)\.(?:csv|json)\b",
                         r"recording \1", message)
    return _DIRECTORIES.sub("", message)


def install(app: FastAPI, data_dir: Path) -> None:
    """The handlers that turn every refusal into the format."""
    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, exc: RequestValidationError):
        return validation_refusal(exc)

    @app.exception_handler(HTTPException)
    async def http_error(request: Request, exc: HTTPException):   # 404/405 of the router
        response = refusal(exc.status_code, str(exc.detail))
        response.headers.update(exc.headers or {})
        return response

    @app.exception_handler(Exception)
    async def bug(request: Request, exc: Exception):   # the traceback still goes to the log
        return refusal(500, f"internal error ({type(exc).__name__}); the daemon's log has it")

    for error_type, status in STATUS:
        def handler(request: Request, exc: Exception, status=status):
            message = public(_message(exc), data_dir)
            return refusal(status, message, getattr(exc, "field", None) or field_of(message))
        app.add_exception_handler(error_type, handler)


def _message(exc: Exception) -> str:
    if isinstance(exc, FileNotFoundError):
        # our own say what is missing in args[0]; the OS's are (errno, strerror, filename)
        text = exc.args[0] if exc.args and isinstance(exc.args[0], str) else None
        return text or f"not found: {Path(exc.filename or '').name or 'no such file'}"
    return str(exc)
