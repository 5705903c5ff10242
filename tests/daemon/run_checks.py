"""The run bookkeeping every daemon test may check after any command."""


def check_bookkeeping(service) -> None:
    """A running run is the one the crane follows and the one being recorded; no other run
    says "running"."""
    active = service.runs.active
    running = [r for r in service.runs.history if r.status == "running"]
    assert running == ([active] if active else [])
    if active is not None:
        assert service.motion is active.motion
        assert service.recorder.active == active.recording
