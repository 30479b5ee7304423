"""The client's job object: when a job counts as stopped (what `wait` waits for)."""

from __future__ import annotations

from efabric.client.jobs import Job


def test_an_interrupted_job_the_server_will_rerun_is_not_final():
    base = {"id": "abc", "number": 3}
    assert not Job.from_json({**base, "status": "interrupted", "stopped": False}).final
    assert Job.from_json({**base, "status": "interrupted", "stopped": True}).final
    assert Job.from_json({**base, "status": "interrupted"}).final  # a server without `stopped`
    assert not Job.from_json({**base, "status": "running", "stopped": False}).final
    assert Job.from_json({**base, "status": "done", "stopped": True}).final
