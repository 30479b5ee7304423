"""The efabric service's Python SDK: bundle a scene, submit it, stream its frames, fetch results.

    with Client("http://127.0.0.1:8765", token) as client:
        job = client.submit("scene.toml")
        for frame in client.frames(job.id):  # StreamFrame: index, time, positions (n, 3)
            ...
        client.download_all(client.wait(job.id).id, "out")
"""

from efabric.client.aio import AsyncClient
from efabric.client.bundle import bundle_scene
from efabric.client.jobs import Job, JobPage, ReadLink
from efabric.client.sync import Client

__all__ = ["AsyncClient", "Client", "Job", "JobPage", "ReadLink", "bundle_scene"]
