"""The model workbench over REST, on a recording the daemon just made (in a worker process)."""

import asyncio
import os
import socket
import time

import httpx
import pytest

from antiswing.daemon import analysis
from daemon_harness import AUTH, TOKEN, api, make_service, ticks, until


def run(coro):
    return asyncio.run(coro)


@pytest.fixture(scope="module", autouse=True)
def worker():
    yield
    analysis.shutdown()


def test_compare_friction_effects_and_refusals(tmp_path):
    service = make_service(tmp_path, start={"x": 0.6})

    async def scenario():
        async with api(service) as client:
            await client.post("/api/driver/enable", headers=AUTH)
            name = (await client.post("/api/identify", headers=AUTH, json={
                "axes": ["x"], "duration_s": 8.0})).json()["recording"]
            await until(lambda: service.runs.active is None, service)
            await asyncio.to_thread(service.recorder.wait)
            base = f"/api/recordings/{name}"
            out = {
                "compare": await client.post(f"{base}/model/compare", headers=AUTH,
                                             json={"horizon_s": 1.0}),
                "friction": await client.post(f"{base}/friction", headers=AUTH,
                                              json={"axis": "x"}),
                "effects": await client.get("/api/effects"),
                "bad_action": await client.post(f"{base}/model/explain", headers=AUTH),
                "bad_model": await client.post(f"{base}/model/fit", headers=AUTH,
                                               json={"model": "nope"}),
                "no_token": await client.post(f"{base}/model/compare"),
                "missing": await client.post("/api/recordings/nothing/friction", headers=AUTH),
            }
            started = await client.post("/api/recordings", headers=AUTH, json={"name": "live"})
            await ticks(service, 5)
            out["active"] = await client.post("/api/recordings/live/friction", headers=AUTH)
            assert started.status_code == 200
            return out

    out = run(scenario())
    compare = out["compare"]
    assert compare.status_code == 200, compare.text
    assert out["friction"].status_code == 200, out["friction"].text
    # the recording comes from the base model itself (ideal sensors): it predicts x almost exactly
    assert compare.json()["fit_percent"]["x"] > 90.0
    assert set(compare.json()["rms"]) == {"x", "gamma", "phi", "theta"}
    assert set(out["friction"].json()["params"]) == {"coulomb_pos_v", "coulomb_neg_v",
                                                     "viscous_pos_vs", "viscous_neg_vs"}
    assert "stiction" in [e["effect"] for e in out["effects"].json()["effects"]]
    assert out["bad_action"].status_code == 422 and "action" in out["bad_action"].json()["error"]
    assert out["bad_model"].status_code == 422 and "nope" in out["bad_model"].json()["error"]
    assert out["no_token"].status_code == 401
    assert out["missing"].status_code == 404
    assert out["active"].status_code == 409


# --- files in the data folder that are not sound recordings ----------------------------------

def _good_recording(folder, name="good", seconds=8.0):
    from antiswing.config import default_config
    from antiswing.ident import synth
    from antiswing.recording import write_recording

    config = default_config()
    return write_recording(folder / f"{name}.csv", synth.generate(config, seconds=seconds,
                                                                  seed=1), config)


def _cell(path, line, column, value):
    """The recording with one cell replaced (line as the file numbers them)."""
    text = path.read_text().split("\n")
    index = text[0].split(",").index(column)
    text[line - 1] = ",".join(value if i == index else cell
                              for i, cell in enumerate(text[line - 1].split(",")))
    path.write_text("\n".join(text))


@pytest.fixture()
def data_dir(tmp_path):
    """A data folder with one good recording and one bad thing of each kind beside it."""
    good = _good_recording(tmp_path)
    sidecar = good.with_suffix(".json").read_text()
    for name, text in (("badjson", '{"crane": '), ("alist", "[1, 2]"),
                       ("deep", "[" * 100_000 + "]" * 100_000)):
        (tmp_path / f"{name}.csv").write_bytes(good.read_bytes())
        (tmp_path / f"{name}.json").write_text(text)
    (tmp_path / "binary.csv").write_bytes(good.read_bytes())
    (tmp_path / "binary.json").write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    for name, column in (("huge_x", "x"), ("huge_u", "u_x")):
        (tmp_path / f"{name}.csv").write_bytes(good.read_bytes())
        (tmp_path / f"{name}.json").write_text(sidecar)
        _cell(tmp_path / f"{name}.csv", 101, column, "1e308")
    (tmp_path / "folder.csv").mkdir()
    os.mkfifo(tmp_path / "pipe.csv")                # nobody ever writes to it
    (tmp_path / "pipeside.csv").write_bytes(good.read_bytes())
    os.mkfifo(tmp_path / "pipeside.json")
    return tmp_path


BAD_FILES = {   # name: (status, words of the refusal; the file is named as the recording, not by path)
    "badjson": (422, "not valid JSON: Expecting value at line 1 column 11"),
    "alist": (422, "the sidecar must be a JSON object"),
    "deep": (422, "not valid JSON: nested more than 32 levels deep at line 1 "
                  "column 33"),
    "binary": (422, "line 1: not UTF-8 text"),
    "huge_x": (422, "line 101, column 'x': 1e+308 m is beyond the plausible"),
    "huge_u": (422, "line 101, column 'u_x': 1e+308 V is beyond the plausible"),
    "folder": (422, "recording 'folder' is not a regular file (it is a directory)"),
    "pipe": (422, "recording 'pipe' is not a regular file (it is a named pipe (FIFO))"),
    "pipeside": (422, "not a regular file (it is a named pipe (FIFO))"),
}


def test_bad_files_in_the_data_folder_are_refused_and_the_worker_goes_on(data_dir):
    """Each was a 500 (RecursionError, ValueError, LinAlgError) or, for a FIFO, a worker hung
    for good with every later job behind it."""
    service = make_service(data_dir)

    async def scenario():
        async with api(service) as client:
            listing = (await client.get("/api/recordings")).json()
            out = {}
            for name in BAD_FILES:
                base = f"/api/recordings/{name}"
                out[name] = [await client.post(f"{base}/model/compare", headers=AUTH),
                             await client.post(f"{base}/model/diagnose", headers=AUTH),
                             await client.post(f"{base}/friction", headers=AUTH)]
                if name not in ("huge_x", "huge_u"):
                    out[name].append(await client.get(f"{base}/sidecar"))
                if name in ("folder", "pipe"):
                    out[name].append(await client.get(base))          # the download
            good = await client.post("/api/recordings/good/model/compare", headers=AUTH)
            newline = await client.get("/api/recordings/good%0A/sidecar")
            return listing, out, good, newline

    listing, out, good, newline = run(scenario())
    names = {entry["name"] for entry in listing}
    assert "good" in names and not {"folder", "pipe"} & names   # regular files only
    for name, (status, words) in BAD_FILES.items():
        for response in out[name]:
            assert response.status_code == status, (name, response.text)
            body = response.json()
            assert set(body) >= {"error", "field"} and words in body["error"], (name, body)
    assert good.status_code == 200 and good.json()["fit_percent"]["x"] > 90.0
    assert newline.status_code == 422 and "recording name" in newline.json()["error"]


# --- the worker's queue limit, time-out and cancellation --------------------------------------

@pytest.fixture()
def limits():
    yield analysis.configure
    analysis.shutdown()
    analysis.configure(max_queued=analysis.MAX_QUEUED, timeout_s=analysis.TIMEOUT_S)


def test_a_full_queue_is_refused_busy_and_a_slow_job_times_out(tmp_path, limits):
    _good_recording(tmp_path)
    service = make_service(tmp_path)
    limits(max_queued=1)
    url = "/api/recordings/good/model/diagnose"
    compare = "/api/recordings/good/model/compare"

    async def scenario():
        async with api(service) as client:
            crowd = await asyncio.gather(*(client.post(compare, headers=AUTH) for _ in range(3)))
            first_pid = analysis.worker().pid
            limits(timeout_s=0.2)      # a diagnose takes seconds: this one is stopped
            slow = await client.post(url, headers=AUTH)
            killed = analysis.worker().replaced
            limits(timeout_s=analysis.TIMEOUT_S)
            after = await client.post("/api/recordings/good/model/compare", headers=AUTH)
            return crowd, first_pid, slow, killed, after, analysis.worker().pid

    crowd, first_pid, slow, killed, after, pid = run(scenario())
    codes = sorted(response.status_code for response in crowd)
    assert codes[0] == 200 and codes[-1] == 503, codes
    busy = next(r for r in crowd if r.status_code == 503).json()
    assert busy["error"].startswith("analysis worker busy: 1 job waiting") and "field" in busy
    assert all(r.json()["fit_percent"]["x"] > 90 for r in crowd if r.status_code == 200)
    assert slow.status_code == 503 and "longer than 0.2 s" in slow.json()["error"]
    assert killed == 1
    assert after.status_code == 200 and pid != first_pid   # a fresh worker took the next job


def test_a_cancelled_request_stops_its_job(tmp_path, limits):
    _good_recording(tmp_path)
    service = make_service(tmp_path)

    async def scenario():
        async with api(service) as client:
            await client.post("/api/recordings/good/model/compare", headers=AUTH)   # warm up
            pid = analysis.worker().pid
            request = asyncio.create_task(
                client.post("/api/recordings/good/model/diagnose", headers=AUTH))
            await until(lambda: analysis.worker().running, service)
            request.cancel()
            with pytest.raises(asyncio.CancelledError):
                await request
            await until(lambda: analysis.worker().replaced == 1, service)
            queued = [asyncio.create_task(client.post(
                "/api/recordings/good/model/diagnose", headers=AUTH)) for _ in range(2)]
            await until(lambda: analysis.worker().running, service)
            queued[1].cancel()                 # still waiting: it just leaves the queue
            done = await queued[0]
            return pid, done, analysis.worker().replaced

    pid, done, replaced = run(scenario())
    assert done.status_code == 200 and replaced == 1


def _wait_for(predicate, what, limit_s=60.0):
    """Poll until predicate() holds (a guard against hanging, not a performance bound)."""
    deadline = time.monotonic() + limit_s
    while not predicate():
        assert time.monotonic() < deadline, f"{what} did not happen"
        time.sleep(0.02)


@pytest.mark.integration
def test_a_client_that_hangs_up_on_a_real_server_stops_its_job(tmp_path, limits):
    """uvicorn does not cancel a handler whose client left; the route notices the disconnect
    and the worker stops the job instead of finishing a diagnose nobody reads."""
    from antiswing.daemon.loop import RealClock
    from antiswing.daemon.server import BackgroundServer

    _good_recording(tmp_path)
    service = make_service(tmp_path, clock=RealClock())
    with BackgroundServer(service, TOKEN) as server:
        sock = socket.create_connection((server.host, server.port))
        sock.sendall((f"POST /api/recordings/good/model/diagnose HTTP/1.1\r\nHost: daemon\r\n"
                      f"Authorization: Bearer {TOKEN}\r\nContent-Length: 0\r\n\r\n").encode())
        _wait_for(lambda: analysis.worker().running, "the job's start")
        sock.close()                                   # the client hangs up mid-diagnose
        _wait_for(lambda: analysis.worker().replaced == 1, "the job's stop")
        with httpx.Client(base_url=server.url, timeout=120) as client:
            after = client.post("/api/recordings/good/model/compare", headers=AUTH)
    assert after.status_code == 200, after.text
