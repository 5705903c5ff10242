"""The Model tab in headless Chromium, by clicks, against a real daemon whose simulated crane has
an effect its parameter file does not mention (a rail tilted along the trolley's travel).

One module, one page, in order: an identification run by clicks, the Model tab preselects it,
Compare shows the fit, Diagnose's progress bar advances and names the hidden effect first, Add
lowers the ladder's second step below its first and brings the 3D ghost closer to the load, the
E-STOP stays uncovered throughout; a bad CSV is refused with its line and column and nothing
stored; a cancelled diagnose frees the page at once; the crane file learnt is saved and applied.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import httpx
import pytest

from antiswing.config import default_config
from antiswing.daemon.analysis import DEFAULT_WORKER_NICE
from antiswing.ident import synth
from antiswing.recording import write_recording
from antiswing.sim.effects import parse_effects
from browser_harness import (chromium, click, needs_chromium, on_top_in_view, open_page,
                             running_console, wait_for)
from console_harness import RunningDaemon, stop_process

pytestmark = [pytest.mark.integration, pytest.mark.slow, needs_chromium]

HIDDEN = "rail_tilt:x"
IDENT_S = 12          # one period of the excitation (39): enough for the tilt to stand out
LONG_S = 600          # [s] the cancelled diagnose's recording
SLOW_S = 90.0         # a job on a loaded 2-core machine; quick when the machine is quiet
# a folder: the main test saves the Model tab's screenshots there (docs/figures/model_*.png)
FIGURES = os.environ.get("ANTISWING_FIGURES")


@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    # the workers at the priority they have in use (the suite runs them at the daemon's own
    # to be quick): at the same priority a diagnose starves the page of CPU on a 2-core
    # machine, and a click waits for the diagnose's end
    running = RunningDaemon(tmp_path_factory.mktemp("hidden-tilt"),
                            extra_args=("--effects", HIDDEN),
                            env={"ANTISWING_WORKER_NICE": str(DEFAULT_WORKER_NICE)})
    yield running
    stop_process(running.proc)


@pytest.fixture(scope="module")
def page(daemon, tmp_path_factory):
    with running_console(daemon) as url, \
            chromium(tmp_path_factory.mktemp("chromium-profile"), accept_downloads=True,
                     viewport={"width": 1280, "height": 800}) as ctx:
        page = open_page(ctx, url)
        page.set_default_timeout(120_000)   # a loaded machine: clicks wait for a busy page
        yield page


@pytest.fixture(scope="module")
def recorded(page, daemon):
    """An identification run made by clicks; the name of its recording."""
    page.get_by_text("Identification", exact=True).click()
    click(page, "Take control")
    wait_for(lambda: daemon.status()["lease"]["held"], "the console to take the lease")
    click(page, "Enable drives")
    wait_for(lambda: daemon.status()["driver"]["state"] == "enabled", "the drives to enable")
    click(page, "Go to mid-travel")
    wait_for(lambda: (daemon.status()["run"]["last"] or {}).get("status") == "done",
             "the move to mid-travel", 60)
    # the move leaves the load nearly at rest: the identification's excitation swings it by
    # up to 0.4 rad from rest, and a swing left over would add to that up to the daemon's limit
    assert abs(daemon.status()["sample"]["phi"]) < 0.1
    page.get_by_label("Duration [s]").fill(str(IDENT_S))
    page.get_by_label("Duration [s]").press("Enter")
    click(page, "Run identification")
    run = wait_for(lambda: (daemon.status()["run"]["last"] or {}).get("kind") ==
                   "identification" and daemon.status()["run"]["last"], "the run to start")
    wait_for(lambda: daemon.status()["run"]["last"]["status"] != "running", "the run to end",
             IDENT_S + 30)
    assert daemon.status()["run"]["last"]["status"] == "done"
    page.get_by_text("Model", exact=True).click()
    return run["recording"]


def choose(page, label: str, option: str) -> None:
    """Pick `option` in the dropdown `label` (a combobox: click it, then the option)."""
    page.get_by_label(label).click()
    page.get_by_role("option", name=option, exact=True).click()
    wait_for(lambda: page.get_by_label(label).input_value() == option, f"{label} = {option}")


def text(page) -> str:
    return page.locator("body").inner_text()


def number(pattern: str, page) -> float | None:
    found = re.search(pattern, text(page))
    return float(found[1]) if found else None


def ladder(page) -> dict[int, float]:
    return {int(k): float(e) for k, e in re.findall(r"step (\d+)\s.*?E = ([\d.]+)", text(page))}


def mean_ghost_distance(page) -> float | None:
    return number(r"([\d.]+) mm on average", page)


def figure(page, name: str, anchor=None) -> None:
    """A screenshot for the docs when ANTISWING_FIGURES names a folder; `anchor` is scrolled
    into the Model tab's view first."""
    if not FIGURES:
        return
    if anchor is not None:
        anchor.scroll_into_view_if_needed()
    page.wait_for_timeout(500)       # the charts' and scene's next frame
    page.screenshot(path=str(Path(FIGURES) / f"model_{name}.png"))


def failed(page) -> str | None:
    """The Model tab's report of a job that failed ("⚠ diagnose: …"), else None: a test
    waiting for a result stops at once instead of at its time-out."""
    found = re.search(r"⚠ (compare|diagnose|add|save)[^\n]*", text(page))
    return found[0] if found else None


def estop_uncovered(page) -> bool:
    return on_top_in_view(page, page.get_by_role("button", name="E-STOP"))


WATCH_PROGRESS = """() => { window.progressSeen = []; window.countsSeen = [];
    new MutationObserver((records) => {
        for (const bar of document.querySelectorAll('[role=progressbar]'))
            window.progressSeen.push(Number(bar.getAttribute('aria-valuenow')));
        for (const record of records) {     // the changed node's own text, not a page's
            const changed = record.target.textContent || '';
            const found = changed.length < 400 && changed.match(/candidate \\d+\\/\\d+/);
            if (found) window.countsSeen.push(found[0]); } })
        .observe(document.body, {subtree: true, childList: true, characterData: true,
                                 attributes: true, attributeFilter: ['aria-valuenow']}); }"""


def progress_seen(page) -> list[float]:
    """Every value the progress bar showed since WATCH_PROGRESS ran (recorded by the page
    itself: a loaded machine's test would miss values polling from outside)."""
    return page.evaluate("() => window.progressSeen")


def test_compare_diagnose_add_by_clicks_the_error_falls_and_the_ghost_closes_in(page, recorded):
    # the run that just ended is the one to model
    wait_for(lambda: page.get_by_label("Recording to model").input_value() == recorded,
             "the run to be preselected")
    assert estop_uncovered(page)
    click(page, "Compare")
    fit_x = wait_for(lambda: number(r"x\s+([\d.]+) %", page), "compare's fit numbers", SLOW_S)
    assert 0 < fit_x < 99        # the tilt is missing: the trolley is predicted poorly
    figure(page, "compare", page.locator(".fit-percent").first)
    click(page, "Replay in 3D")
    before = wait_for(lambda: mean_ghost_distance(page), "the replay's ghost")
    assert estop_uncovered(page)   # during the replay too
    click(page, "Jump to worst window")
    # held where the ghost is farthest off in the model's worst window: farther than on average
    now = lambda: number(r"ghost load ([\d.]+) mm from", page) or 0.0
    peeled = wait_for(lambda: now() > before and now(), "the ghost to be off the load")
    figure(page, "ghost", page.get_by_text("Replay time [s]"))
    page.get_by_role("button", name="Play", exact=True).click()
    wait_for(lambda: now() != peeled, "the replay to go on")
    click(page, "Pause")

    page.evaluate(WATCH_PROGRESS)
    click(page, "Diagnose")
    # waited for by the browser itself: polling the whole page's text from here ten times a
    # second would keep the page's main thread too busy to show the job's progress as it comes
    page.get_by_text(re.compile(r"^Verdict:|⚠ diagnose")).first.wait_for(
        timeout=SLOW_S * 1000)
    assert not failed(page), failed(page)
    seen = progress_seen(page)     # asserted at the end: the rest does not depend on it
    first = page.locator(".candidate").first
    assert first.get_attribute("data-label") == HIDDEN
    assert "missing: rail_tilt:x" in text(page)
    figure(page, "diagnose", first)

    click(page, f"Add {HIDDEN}")
    steps = wait_for(lambda: len(ladder(page)) >= 2 and ladder(page), "the ladder's 2nd step",
                     2 * SLOW_S)
    assert steps[2] < steps[1]
    assert f"`{HIDDEN}.tilt_rad`" in text(page) or "rail_tilt:x.tilt_rad" in text(page)
    after = wait_for(lambda: (mean_ghost_distance(page) or before) < before and
                     mean_ghost_distance(page), "the ghost to be redrawn", SLOW_S)
    assert after < 0.5 * before
    figure(page, "ladder", page.get_by_text("Error ladder", exact=True))
    assert estop_uncovered(page)

    click(page, "Undo")
    wait_for(lambda: len(ladder(page)) <= 1, "the ladder to shrink")
    click(page, f"Add {HIDDEN}")
    wait_for(lambda: len(ladder(page)) >= 2, "the step back", 2 * SLOW_S)
    click(page, "Close replay")
    wait_for(lambda: "Replay closed" in text(page), "the live view back")
    # the bar filled (its counting off is followed by the cancel test, on a longer run: the
    # console sends each count as it comes, but the page's connection keeps only the newest
    # of those not yet sent, and a loaded machine's page may take this short job's only at
    # its end)
    assert max(seen) == 100


def test_a_csv_with_a_bad_row_is_refused_with_line_and_column_and_nothing_stored(
        page, daemon, recorded, tmp_path):
    csv = httpx.get(f"{daemon.url}/api/recordings/{recorded}", timeout=10).text.splitlines()
    header = csv[0].split(",")
    row = csv[5].split(",")
    row[header.index("phi")] = "abc"
    csv[5] = ",".join(row)
    bad = tmp_path / "bad-run.csv"
    bad.write_text("\n".join(csv) + "\n")
    names = lambda: {r["name"] for r in httpx.get(f"{daemon.url}/api/recordings",
                                                  timeout=5).json()}
    stored = names()
    with page.expect_file_chooser() as chooser:
        click(page, "Import CSV from disk")
    chooser.value.set_files(str(bad))
    refusal = wait_for(lambda: re.search(r"bad-run\.csv refused.*", text(page)),
                       "the refusal", SLOW_S)[0]
    assert "line 6" in refusal and "column phi" in refusal, refusal
    assert names() == stored


def put_recording(daemon, name: str, seconds: float) -> str:
    """A `seconds` run of the same crane, simulated and put in the daemon's folder as `name`."""
    config = default_config()
    columns = synth.generate(config, parse_effects(HIDDEN), seconds=seconds, seed=2)
    folder = daemon.root / "recordings"
    folder.mkdir(exist_ok=True)      # the daemon makes it at its first run's end
    write_recording(folder / f"{name}.csv", columns, config,
                    {"kind": "identify"})
    return name


@pytest.fixture(scope="module")
def long_recording(daemon) -> str:
    """A LONG_S run: its diagnose takes most of a minute on a quiet machine."""
    return put_recording(daemon, "long-run", LONG_S)


def newest_job(daemon) -> dict:
    jobs = httpx.get(f"{daemon.url}/api/model/jobs", timeout=10).json()["jobs"]
    return jobs[0] if jobs else {}


def children(pid: int) -> set[int]:
    """The processes `pid` started that still run (the daemon's workers), from /proc."""
    found = set()
    for entry in Path("/proc").iterdir():
        try:
            # after the parenthesised name: the state, then the parent's pid
            state, parent = (entry / "stat").read_text().rsplit(")", 1)[1].split()[:2]
        except (OSError, ValueError):
            continue
        if int(parent) == pid and state != "Z":
            found.add(int(entry.name))
    return found


# Alone: beside another test process the page's click on Cancel lands after the diagnose has
# ended in all three tries (the fresh-clone CI run of 2026-12-21).
@pytest.mark.exclusive
def test_cancelling_a_diagnose_stops_its_worker_and_frees_the_page_at_once(
        page, daemon, long_recording):
    # a short recording for the compare after the cancel, simulated, not run by clicks: this
    # test runs alone (the suite's exclusive part), where an identification run's 40 s of
    # setup would be 40 s more of the whole suite
    short = put_recording(daemon, "short-run", IDENT_S)
    page.get_by_text("Model", exact=True).click()
    click(page, "Refresh")
    choose(page, "Recording to model", long_recording)
    tried = []       # (the job's state after the cancel, what the page said): on failure
    for attempt in range(3):
        before = newest_job(daemon).get("job")
        click(page, "Diagnose")
        # Cancel once the job is in the worker: not later (on a loaded machine a click on
        # this page takes seconds to land, and the diagnose of a whole LONG_S run may be
        # over by then), and not from its progress (the first count can come late)
        job = wait_for(lambda: (lambda j: j.get("job") != before and j.get("state") == "running"
                                and j)(newest_job(daemon)) or failed(page),
                       "the diagnose to run", 3 * SLOW_S)
        assert not failed(page), failed(page)
        assert (job["action"], job["recording"]) == ("diagnose", long_recording)
        workers = children(daemon.proc.pid)
        click(page, "Cancel")
        said = wait_for(lambda: re.search(r"Cancelled: (job \w+ cancelled|nothing was running|"
                                          r"cancelled \(the daemon said[^)]*\)*)", text(page)),
                        "the cancel to be shown", 30)[0]
        state = httpx.get(f"{daemon.url}/api/model/jobs/{job['job']}", timeout=10).json()
        tried.append((state["state"], said))
        if state["state"] == "cancelled":
            assert f"job {job['job']} cancelled" in said
            break
        # the diagnose ended before the click landed: the page says so, and is free too
        assert state["state"] == "done" and "job " + job["job"] not in said, (state, said)
    stopped = workers - children(daemon.proc.pid)
    assert len(stopped) == 1, (workers, stopped, tried)   # its worker process was stopped
    choose(page, "Recording to model", short)
    click(page, "Compare")          # usable at once: the next job runs
    wait_for(lambda: "predict: done" in text(page), "a compare after the cancel", SLOW_S)


def test_the_crane_file_learnt_is_saved_and_applied(page, daemon, recorded):
    """With the model the first test built (rail_tilt:x added): run the module whole."""
    click(page, "Disable drives")     # a crane file is applied to a crane at rest
    wait_for(lambda: daemon.status()["driver"]["state"] != "enabled", "the drives to stop")
    click(page, "Save as crane file")
    wait_for(lambda: "saved identified-crane" in text(page), "the crane file", SLOW_S)
    click(page, "Apply to the crane")
    wait_for(lambda: "identified-crane applied" in text(page), "the crane file applied", 60)
    config = daemon.operator("GET", "/api/config").json()
    saved = daemon.operator("GET", "/api/cranes/identified-crane").json()
    tilt = saved["effects"][HIDDEN]["tilt_rad"]
    assert config["effects"][HIDDEN]["tilt_rad"] == pytest.approx(tilt)
    assert tilt == pytest.approx(0.03, rel=0.2)      # the sim's hidden tilt
    assert estop_uncovered(page)
