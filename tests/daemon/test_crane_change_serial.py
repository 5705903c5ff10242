"""The issue's second reproduction, on the serial link: PUT /api/crane {"load_mass_kg": 10000}
under a swinging load, through the board emulator on a real pseudo-terminal (stepped by the
driver's polls, so the daemon's virtual clock paces it)."""

import asyncio

from antiswing.daemon.loop import FastClock
from antiswing.daemon.service import CraneService
from antiswing.drivers.emulator import BoardEmulator
from antiswing.drivers.serial import SerialDriver
from antiswing.sim.params import default_config
from daemon_harness import AUTH, api, frames, ticks

PATIENT = {"sample_timeout_periods": 50, "reply_timeout_s": 2.0}


def test_a_heavy_load_setting_under_a_swinging_load_is_refused_on_the_board(tmp_path):
    config = default_config()

    async def scenario(device):
        driver = SerialDriver(config, device=device, **PATIENT)
        service = CraneService(driver, config, tmp_path, clock=FastClock())
        async with api(service) as client:
            await client.post("/api/driver/enable", headers=AUTH)
            await ticks(service, 250)
            sub = service.telemetry.subscribe(maxlen=10_000)
            refused = await client.put("/api/crane", headers=AUTH,
                                       json={"load_mass_kg": 10000})
            await ticks(service, 100)
            return refused, frames(sub), (await client.get("/api/status")).json()

    with BoardEmulator(config, paced=False, start={"x": 0.6, "phi": 0.15}) as board:
        refused, got, status = asyncio.run(scenario(board.device))
    assert refused.status_code == 409 and "swing amplitude" in refused.json()["error"]
    assert status["crane"]["load_mass_kg"] == 0.6 and not status["stop"]["latched"]
    # the law in force is still the one for the real load: no saturated drive, no runaway
    assert max(abs(f["u_x"]) for f in got) < 10.0
    assert all(0.05 < f["x"] < 1.2 for f in got)
