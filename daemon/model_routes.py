"""The Model tab's routes (docs/daemon.md, "Model workbench"): recordings imported from the
user's disk, workbench jobs with progress and cancel, crane files learnt from a recording.

Registered by `register()` from daemon/app.py, ahead of the routes whose paths would shadow
these (`/api/recordings/{name}/model/{action}` matches `…/model/jobs` too). Nothing here
touches the driver: imports and jobs run in worker processes, a crane file is applied through
the control loop like PUT /api/crane.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import Depends, FastAPI, Request
from fastapi.responses import FileResponse, JSONResponse, Response
from pydantic import Field

from antiswing.daemon import analysis, importer, schemas
from antiswing.daemon.bodylimit import raise_bound
from antiswing.daemon.cranes import CraneFiles
from antiswing.daemon.jobs import JobBook
from antiswing.daemon.refusals import public, refusal
from antiswing.daemon.service import CraneService
from antiswing.errors import (ConfigError, ConflictError, IdentificationError, InputError,
                              RecordingError)
from antiswing.sim.effects import parse_effects

MAX_MODEL_ITEMS = 32
ModelItem = Annotated[str, Field(min_length=1, max_length=400,
                                 description="an effect NAME[:AXIS], or a user term "
                                             "term:CHANNEL:EXPRESSION or sensor:CHANNEL:EXPRESSION "
                                             "with its settings")]
ModelList = Annotated[list[ModelItem], Field(max_length=MAX_MODEL_ITEMS)]


class CraneFileBody(schemas.Body):
    """A crane file to learn: `model`'s effects fitted on `recording`, stored as `name`."""

    name: schemas.RecordName
    recording: schemas.RecordName
    model: Annotated[list[ModelItem], Field(min_length=1, max_length=MAX_MODEL_ITEMS)]
    horizon_s: schemas.bounded(0.0, 600.0, "prediction horizon [s]", exclusive_low=True) = 1.0


class JobBody(schemas.Body):
    """A workbench job on a recording (docs/workbench.md for what each action computes)."""

    action: Literal["compare", "diagnose", "fit", "ladder", "predict"]
    model: ModelList = Field(default_factory=list)
    horizon_s: schemas.bounded(0.0, 600.0, "prediction horizon [s]", exclusive_low=True) = 1.0


USER_TERMS = ("term:", "sensor:")   # a user term's formula: parsed by the workbench


def checked_model(items: list[str]) -> list[str]:
    """The model list as given, refused now (422, field `model`) when the workbench would
    refuse it: one effect per item, every effect and axis known. A user term (`term:…`,
    `sensor:…`, commas and all) is one item whose formula the workbench parses in the worker
    (sympy stays out of the control loop's process): a mistake there fails the job, or the
    crane file, in one line naming its position."""
    effects = [item for item in items if not item.startswith(USER_TERMS)]
    for index, item in enumerate(items):
        if item in effects and "," in item:
            raise InputError(f"model: item {index} ({schemas.printable(item)[:40]!r}) holds a "
                             "comma; give one effect per item")
    try:
        parse_effects(",".join(effects))
    except InputError as exc:
        raise InputError(f"model: {exc}") from None
    return items


def register(app: FastAPI, service: CraneService, token, operator, reader) -> None:
    """Add the Model tab's routes; `token`, `operator`, `reader` are app.py's guards."""
    jobs = JobBook(service.recorder.data_dir)
    app.state.jobs = jobs
    raise_bound(app, importer.IMPORT_PATH, importer.MAX_IMPORT_BYTES)
    _import_route(app, service, token)
    _job_routes(app, service, jobs, token, reader)
    _crane_routes(app, service, CraneFiles(service.recorder.data_dir), token, operator, reader)


def finished_recording(service: CraneService, name: str):
    """The path of a recording that is not being written (404 unknown, 409 still recording)."""
    if name == service.recorder.active:
        raise ConflictError(f"recording {name!r} is still being written")
    return service.recorder.path_of(name)


def _job_routes(app: FastAPI, service: CraneService, jobs: JobBook, token, reader) -> None:
    @app.post("/api/recordings/{name}/model/jobs", dependencies=[Depends(token)],
              status_code=202, openapi_extra=schemas.openapi_body(JobBody))
    async def start_job(name: str, body: JobBody = schemas.parsed(JobBody)) -> dict[str, Any]:
        """Start a workbench job; poll GET /api/model/jobs/{job} for progress and result."""
        path = finished_recording(service, name)
        model = checked_model(body.model)
        if body.action == "fit" and not model:
            raise InputError("model: fit needs the effects to fit")
        job = jobs.start(body.action, path, name, model, body.horizon_s)
        return {"job": job.id, "state": job.state}

    @app.get("/api/model/jobs", dependencies=[Depends(reader)])
    async def list_jobs() -> dict[str, Any]:
        return {"jobs": jobs.describe_all()}

    @app.get("/api/model/jobs/{job_id}", dependencies=[Depends(reader)])
    async def get_job(job_id: str) -> Response:
        """The job: state, progress, error, and the result once done."""
        return Response(jobs.get(job_id).document(), media_type="application/json")

    @app.delete("/api/model/jobs/{job_id}", dependencies=[Depends(token)])
    async def cancel_job(job_id: str) -> dict[str, Any]:
        """Cancel: a queued job leaves the queue, a running one's worker is stopped (the next
        job starts at once); answered once the worker is stopped."""
        job = await jobs.cancel(job_id)
        return {"job": job.id, "state": job.state}


def _import_route(app: FastAPI, service: CraneService, token) -> None:
    @app.exception_handler(importer.ImportRefused)
    async def refused(request: Request, exc: importer.ImportRefused) -> JSONResponse:
        message = public(str(exc), service.recorder.data_dir)
        return refusal(422, message, exc.field, detail=message, line=exc.line,
                       column=exc.column)

    @app.post(importer.IMPORT_PATH, dependencies=[Depends(token)], status_code=201,
              openapi_extra={"requestBody": {"required": True, "content": {
                  "multipart/form-data": {"schema": {
                      "type": "object", "required": ["csv"], "properties": {
                          "csv": {"type": "string", "format": "binary"},
                          "sidecar": {"type": "string", "format": "binary"},
                          "name": {"type": "string", "pattern": schemas.NAME_PATTERN}}}}}}})
    async def import_recording(request: Request) -> dict[str, Any]:
        """A recording from the user's disk (form fields csv, sidecar, name), validated like
        any recording file; a refusal names the file, line and column, and stores nothing."""
        return await importer.import_recording(request, service.recorder)


def _crane_routes(app: FastAPI, service: CraneService, cranes: CraneFiles, token, operator,
                  reader) -> None:
    @app.post("/api/cranes", dependencies=[Depends(token)], status_code=201,
              openapi_extra=schemas.openapi_body(CraneFileBody))
    async def learn(request: Request, body: CraneFileBody = schemas.parsed(CraneFileBody)
                    ) -> dict[str, Any]:
        """Fit the model's effects on the recording (in the analysis worker) and store the
        recording's parameter file with them as crane file `name`."""
        cranes.check_free(body.name)
        path = finished_recording(service, body.recording)
        model = checked_model(body.model)
        try:
            learnt = await analysis.run(analysis.crane_file_job, str(path), list(model),
                                        body.horizon_s, gone=request.is_disconnected)
        except (RecordingError, IdentificationError) as exc:
            exc.field = "horizon_s" if str(exc).startswith("horizon_s") else "recording"
            raise
        except (InputError, ConfigError) as exc:
            exc.field = "horizon_s" if str(exc).startswith("horizon_s") else "model"
            raise
        about = {key: learnt[key] for key in ("model", "fitted", "fit_percent",
                                              "normalised_error")}
        cranes.save(body.name, learnt["parameters"], {
            "recording": body.recording, "horizon_s": body.horizon_s, **about})
        return {"name": body.name, "params": learnt["parameters"], **about}

    @app.get("/api/cranes", dependencies=[Depends(reader)])
    async def list_cranes() -> dict[str, Any]:
        return {"cranes": cranes.list()}

    @app.get("/api/cranes/{name}", dependencies=[Depends(reader)],
             response_class=FileResponse)
    async def download(name: str):
        """The parameter file itself (docs/formats.md §1)."""
        return FileResponse(cranes.path_of(name), media_type="application/json",
                            filename=f"{name}.json")

    @app.get("/api/cranes/{name}/about", dependencies=[Depends(reader)])
    async def about(name: str) -> dict[str, Any]:
        """Where the crane file was learnt and the fitted values with standard errors."""
        return cranes.about(name)

    @app.post("/api/cranes/{name}/apply", dependencies=[Depends(operator)])
    async def apply(name: str) -> dict[str, Any]:
        """Load the crane file into the daemon between runs (409 during a run or while the
        crane moves), with the controller redesigned for it, as PUT /api/crane does."""
        config = cranes.load(name)
        await service.call(service.check_crane_change)   # refused before seconds of design
        # the running law, redesigned for the file's crane (both as the snapshot has them)
        await service.redesign(lambda now: (now.name, now.params, config), service.cmd_crane)
        snapshot = service.snapshot
        return {"applied": name, "config": snapshot.config.to_dict(),
                "controller": service.describe_controller(with_available=False,
                                                          snapshot=snapshot)}
