"""Schemathesis against /openapi.json, bounded: no generated request is a server error, and every
refusal is one line of {"detail": ...}."""

from __future__ import annotations

import schemathesis
from hypothesis import HealthCheck, given, settings

from efabric.server.app import create_app
from efabric.server.settings import ServerConfig

EXAMPLES = 10  # per operation: a bounded run


def test_generated_requests_are_answered_without_a_server_error(tmp_path):
    app = create_app(ServerConfig(data=tmp_path / "data", run_jobs=False, rate=1e6, burst=10**6))
    headers = {"Authorization": f"Bearer {app.state.store.create_token('alice')}"}
    operations = [result.ok() for result in schemathesis.openapi.from_asgi("/openapi.json", app)
                  .get_all_operations()]
    assert len(operations) >= 9

    for operation in operations:
        @given(case=operation.as_strategy())
        @settings(max_examples=EXAMPLES, deadline=None, database=None,
                  suppress_health_check=list(HealthCheck))
        def answered(case):
            response = case.call(headers=headers)
            assert response.status_code < 500, f"{case.method} {case.formatted_path}: {response.text}"
            if response.status_code >= 400:
                detail = response.json()["detail"]
                assert isinstance(detail, str) and "\n" not in detail

        answered()
