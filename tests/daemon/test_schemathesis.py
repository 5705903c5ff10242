"""Property-based requests from the daemon's own OpenAPI schema: no input may cause a 500."""

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error

from antiswing.daemon.app import create_app
from antiswing.daemon.loop import RealClock
from antiswing.daemon.server import BackgroundServer
from daemon_harness import AUTH, TOKEN, make_service

pytestmark = pytest.mark.integration

# The schema comes from an app that is built but not served (cheap at collection time); the
# requests go to a real daemon on loopback, started once for the module.
_app = create_app(make_service("unused-data-dir"), TOKEN)
schema = schemathesis.openapi.from_dict(_app.openapi())


@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    service = make_service(tmp_path_factory.mktemp("schemathesis"), clock=RealClock())
    with BackgroundServer(service, TOKEN) as server:
        yield server


@schema.parametrize()
@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
def test_no_server_error(case, daemon):
    case.call_and_validate(base_url=daemon.url, headers=AUTH, checks=[not_a_server_error],
                           timeout=10)
