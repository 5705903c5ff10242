"""The daemon on the serial link, through the board emulator on a real pseudo-terminal (stepped
by the driver's polls, so the daemon's virtual clock paces it): the issue's PUT /api/crane
{"load_mass_kg": 10000} under a swinging load, and a board that stops answering."""

import asyncio

from antiswing.config import default_config
from antiswing.daemon.loop import FastClock
from antiswing.daemon.service import CraneService
from antiswing.drivers.emulator import BoardEmulator
from antiswing.drivers.serial import SerialDriver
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


def test_a_board_that_stops_answering_faults_once_and_reset_says_why_it_cannot_reopen(
        tmp_path, caplog):
    import logging

    config = default_config()

    async def scenario(board):
        driver = SerialDriver(config, device=board.device, **PATIENT)
        service = CraneService(driver, config, tmp_path, clock=FastClock())
        async with api(service) as client:
            await client.post("/api/driver/enable", headers=AUTH)
            await ticks(service, 20)
            board.stop()                       # the board goes silent (its pty closes)
            await ticks(service, 200)
            status = (await client.get("/api/status")).json()
            reset = await client.post("/api/reset", headers=AUTH)
            after = (await client.get("/api/status")).json()
            return status, reset, after

    board = BoardEmulator(config, paced=False, start={"x": 0.6})
    board.start()
    try:
        with caplog.at_level(logging.INFO, logger="antiswing"):
            status, reset, after = asyncio.run(scenario(board))
    finally:
        board.stop()
    assert status["mode"] == "fault" and status["output"] == {"u_x": 0.0, "u_gamma": 0.0}
    assert status["stop"]["kind"] == "emergency"
    # one line from the daemon (asyncio's serial transport reports the I/O error once, too)
    assert len([r for r in caplog.records if r.levelno >= logging.ERROR
                and r.name.startswith("antiswing")]) == 1
    assert reset.status_code == 503                      # nothing to re-open: it says so
    assert after["mode"] == "fault" and after["fault"] == status["fault"]
