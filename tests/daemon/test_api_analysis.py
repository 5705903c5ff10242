"""The model workbench over REST, on a recording the daemon just made (in a worker process)."""

import asyncio

import pytest

from antiswing.daemon import analysis
from daemon_harness import AUTH, api, make_service, ticks, until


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
