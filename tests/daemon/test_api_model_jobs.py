"""Workbench jobs over a real uvicorn daemon: progress that advances, results fetched late,
cancel that stops the worker, the predict and ladder documents, and the refusals."""

import os

import pytest

from antiswing.daemon import analysis
from model_harness import daemon, wait_job, write_lab_recording

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    data_dir = tmp_path_factory.mktemp("model-jobs")
    write_lab_recording(data_dir)
    with daemon(data_dir) as (service, client):
        yield service, client
    analysis.shutdown()


def start(client, action, model=(), recording="lab", **extra):
    response = client.post(f"/api/recordings/{recording}/model/jobs",
                           json={"action": action, "model": list(model), **extra})
    assert response.status_code == 202, response.text
    return response.json()["job"]


def test_diagnose_progress_advances_then_the_result_names_the_hidden_effect(api):
    _, client = api
    job_id = start(client, "diagnose")
    seen = []
    job = wait_job(client, job_id, seen=seen)
    assert job["state"] == "done", job["error"]
    counted = [p for p in seen if p["step"] is not None]
    assert counted, seen
    steps = [p["step"] for p in counted]
    assert steps == sorted(steps) and len(set(steps)) >= 2      # it moved, never backwards
    assert all(p["of"] == counted[0]["of"] and 1 <= p["step"] <= p["of"] for p in counted)
    assert "candidate" in counted[0]["text"]
    assert job["progress"]["step"] == job["progress"]["of"]     # done: the bar is full
    assert job["result"]["missing"][0] == "stiction:x", job["result"]["verdict"]
    # kept for a late reader, listed without its (large) result
    assert client.get(f"/api/model/jobs/{job_id}").json()["result"] == job["result"]
    listed = client.get("/api/model/jobs").json()["jobs"]
    assert any(j["job"] == job_id and "result" not in j for j in listed)


def test_cancel_stops_the_worker_and_the_next_job_runs_at_once(api):
    _, client = api
    worker = analysis.worker()
    replaced = worker.replaced
    slow = start(client, "diagnose")
    wait_job(client, slow, until=("running",))
    pid = worker.pid
    queued = start(client, "compare")
    waiting = start(client, "compare")
    assert client.get(f"/api/model/jobs/{waiting}").json()["state"] == "queued"
    gone = client.delete(f"/api/model/jobs/{waiting}")         # a queued job just leaves
    assert gone.status_code == 200 and gone.json()["state"] == "cancelled"

    cancelled = client.delete(f"/api/model/jobs/{slow}")
    assert cancelled.json() == {"job": slow, "state": "cancelled"}
    with pytest.raises(ProcessLookupError):                    # answered once it was stopped
        os.kill(pid, 0)
    assert worker.replaced == replaced + 1
    # the job behind it did not wait for the diagnose: it is taken as the worker is killed
    assert client.get(f"/api/model/jobs/{queued}").json()["state"] in ("running", "done")
    after = wait_job(client, queued)
    assert after["state"] == "done" and after["result"]["fit_percent"]["x"] > 50
    slow_job = client.get(f"/api/model/jobs/{slow}").json()
    assert slow_job["state"] == "cancelled" and slow_job["result"] is None
    assert client.get(f"/api/model/jobs/{waiting}").json()["progress"] is None
    again = client.delete(f"/api/model/jobs/{slow}")
    assert again.status_code == 409 and "already ended (cancelled)" in again.json()["error"]


def test_predict_document_joins_the_windows_and_marks_the_worst(api):
    service, client = api
    job = wait_job(client, start(client, "predict", ["stiction:x"], horizon_s=1.0))
    assert job["state"] == "done", job["error"]
    doc = job["result"]
    n = len(doc["t"])
    recorded = service.recorder.read("lab")
    assert doc["decimation"] >= 1 and n == -(-len(recorded) // doc["decimation"])
    assert doc["t"] == recorded.t[::doc["decimation"]].tolist()
    for part in ("measured", "predicted", "free_run"):
        assert {c: len(v) for c, v in doc[part].items() if c != "t"} == dict.fromkeys(
            ("x", "gamma", "phi", "theta"), n)
    assert doc["measured"]["x"] == recorded["x"][::doc["decimation"]].tolist()
    # restarted from the measurement at each window start: equal there, apart in between
    starts = doc["window_starts_s"]
    assert starts == [float(k) for k in range(12)]             # 12 s, back-to-back 1 s windows
    first = doc["t"].index(starts[1])
    assert doc["predicted"]["x"][first] == doc["measured"]["x"][first]
    assert doc["predicted"]["x"][first + 30] != doc["measured"]["x"][first + 30]
    worst = doc["worst_windows"]
    assert len(worst) == 5 and [w["error"] for w in worst] == sorted(
        (w["error"] for w in worst), reverse=True)
    assert all(w["start_s"] in starts and w["end_s"] > w["start_s"] for w in worst)
    assert doc["model"] == ["stiction:x"] and any("stiction" in k for k in doc["params"])
    assert doc["fit_percent"]["x"] > 90


def test_ladder_falls_when_the_hidden_effect_is_added(api):
    _, client = api
    job = wait_job(client, start(client, "ladder", ["stiction:x"]))
    assert job["state"] == "done", job["error"]
    steps = job["result"]["steps"]
    assert [s["model"] for s in steps] == [[], ["stiction:x"]]
    assert steps[1]["normalised_error"] < 0.8 * steps[0]["normalised_error"]
    assert set(steps[1]["fit_percent"]) == {"x", "gamma", "phi", "theta"}


def test_job_refusals_name_the_field(api):
    service, client = api
    unknown_effect = client.post("/api/recordings/lab/model/jobs",
                                 json={"action": "fit", "model": ["nope:x"]})
    assert unknown_effect.status_code == 422 and unknown_effect.json()["field"] == "model"
    two_in_one = client.post("/api/recordings/lab/model/jobs",
                             json={"action": "fit", "model": ["stiction:x,backlash"]})
    assert two_in_one.status_code == 422 and "comma" in two_in_one.json()["error"]
    empty_fit = client.post("/api/recordings/lab/model/jobs", json={"action": "fit"})
    assert empty_fit.status_code == 422 and empty_fit.json()["field"] == "model"
    bad_action = client.post("/api/recordings/lab/model/jobs", json={"action": "explain"})
    assert bad_action.status_code == 422 and bad_action.json()["field"] == "action"
    missing = client.post("/api/recordings/nothing/model/jobs", json={"action": "compare"})
    assert missing.status_code == 404
    anonymous = client.post("/api/recordings/lab/model/jobs", json={"action": "compare"},
                            headers={"Authorization": ""})
    assert anonymous.status_code == 401
    assert client.get("/api/model/jobs/feedfeedfeed").status_code == 404
    # a horizon the recording is too short for fails in the worker, named like a refusal
    job = wait_job(client, start(client, "compare", horizon_s=7.0))
    assert job["state"] == "failed" and job["error"]["field"] == "horizon_s"
    assert job["error"]["status"] == 422 and "two windows" in job["error"]["detail"]
    assert str(service.recorder.data_dir) not in job["error"]["detail"]


def test_user_terms_are_items_of_their_own_commas_and_all(api):
    """Two user terms, each with settings that hold commas, and an effect: fitted together
    (the daemon used to join the list with commas and refuse every `term:` as an unknown
    effect); a formula with a mistake fails the job in one line naming its position."""
    _, client = api
    model = ["stiction:x", "term:x:c*tanh(x_dot/0.02); c=0.0[-2,2]",
             "sensor:phi:(1 + k)*phi; k=0[-0.5,0.5]"]
    job = wait_job(client, start(client, "fit", model))
    assert job["state"] == "done", job["error"]
    assert len(job["result"]["model"]) == 3
    assert any(name.startswith("term:x") for name in job["result"]["params"])
    assert any(name.startswith("sensor:phi") for name in job["result"]["params"])
    bad = wait_job(client, start(client, "fit", ["term:x:c*sin(x_dot"]))
    assert bad["state"] == "failed" and bad["error"]["field"] == "model"
    assert bad["error"]["status"] == 422 and "at character" in bad["error"]["detail"], bad["error"]
