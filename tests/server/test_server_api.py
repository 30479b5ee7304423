"""The HTTP API without workers: tokens, owners, read links, bundle safety, scene checks, paging,
batches, cancel and delete, rate limits, the OpenAPI schema."""

from __future__ import annotations

import stat
import zipfile

import pytest

from efabric.garment.scene import load_scene
from efabric.server.frames import skip_to_newest
from efabric.server.settings import BundleLimits
from tests.server.conftest import SKIRT, Server, make_bundle, serve


def _jobs_left(server: Server) -> int:
    listed = server.client.get("/api/v1/jobs", headers=server.headers).json()
    folders = [p for p in server.app.state.config.jobs_folder.iterdir() if not p.name.startswith(".")]
    assert len(folders) == listed["total"]
    return listed["total"]


def test_health_needs_no_token_and_jobs_need_a_known_one(api: Server):
    assert api.client.get("/api/v1/health").json()["status"] == "ok"
    for headers in ({}, {"Authorization": "Bearer not-a-token"}, {"Authorization": f"Basic {api.token}"}):
        response = api.client.get("/api/v1/jobs", headers=headers)
        assert response.status_code == 401
        assert response.json()["detail"]


def test_another_owners_job_is_not_found(api: Server):
    job = api.submit().json()
    other = {"Authorization": f"Bearer {api.token_for('bob')}"}
    c = api.client
    for response in (c.get(f"/api/v1/jobs/{job['id']}", headers=other),
                     c.post(f"/api/v1/jobs/{job['id']}/cancel", headers=other),
                     c.delete(f"/api/v1/jobs/{job['id']}", headers=other),
                     c.post(f"/api/v1/jobs/{job['id']}/links", headers=other),
                     c.get(f"/api/v1/jobs/{job['id']}/files/summary.json", headers=other)):
        assert response.status_code == 404, response.text
    assert c.get("/api/v1/jobs", headers=other).json() == {"jobs": [], "total": 0}
    assert api.job(job["id"])["status"] == "queued"


def test_a_read_link_reads_its_job_only(api: Server):
    first, second = api.submit().json(), api.submit().json()
    link = api.client.post(f"/api/v1/jobs/{first['id']}/links", headers=api.headers).json()
    assert api.client.get(link["url"]).json()["id"] == first["id"]
    read = {"read": link["token"]}
    assert api.client.get(f"/api/v1/jobs/{second['id']}", params=read).status_code == 404
    assert api.client.post(f"/api/v1/jobs/{first['id']}/cancel", params=read).status_code == 401
    assert api.client.get("/api/v1/jobs", params=read).status_code == 401
    assert api.client.get(f"/api/v1/jobs/{first['id']}", params={"read": "forged"}).status_code == 401


def _symlink_bundle() -> bytes:
    import io

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as archive:
        archive.writestr("scene.toml", SKIRT)
        link = zipfile.ZipInfo("avatar.obj")
        link.external_attr = (stat.S_IFLNK | 0o777) << 16
        archive.writestr(link, "/etc/passwd")
    return buf.getvalue()


BAD_BUNDLES = {
    "traversal": (make_bundle({"scene.toml": SKIRT, "../x.toml": "a"}), 400, "'..' is not allowed"),
    "absolute": (make_bundle({"scene.toml": SKIRT, "/tmp/x.toml": "a"}), 400, "absolute"),
    "symlink": (_symlink_bundle(), 400, "symbolic links"),
    "bomb": (make_bundle({"scene.toml": SKIRT, "zeros.bin": bytes(20_000_000)}), 413, "compression ratio"),
    "files": (make_bundle({"scene.toml": SKIRT} | {f"f{k}.txt": "" for k in range(2000)}), 413,
              "beyond the limit of 2,000 files"),
    "not_zip": (b"PK not really a zip", 400, "not a zip archive"),
}


@pytest.mark.parametrize("case", list(BAD_BUNDLES))
def test_unsafe_bundles_are_refused_and_leave_nothing(api: Server, case: str):
    bundle, status, message = BAD_BUNDLES[case]
    response = api.client.post("/api/v1/jobs", headers=api.headers, files={"bundle": ("b.zip", bundle)})
    assert response.status_code == status, response.text
    assert message in response.json()["detail"]
    assert _jobs_left(api) == 0


def test_an_oversize_upload_is_refused(tmp_path):
    with serve(tmp_path / "data", run_jobs=False, bundle=BundleLimits(upload_bytes=50_000)) as client:
        server = Server(client, client.app.state.store.create_token("alice"))
        bulk = make_bundle({"scene.toml": SKIRT, "noise.bin": bytes(range(256)) * 400},
                           compression=zipfile.ZIP_STORED)
        response = client.post("/api/v1/jobs", headers=server.headers, files={"bundle": ("b.zip", bulk)})
        assert response.status_code == 413
        assert "upload" in response.json()["detail"]
        big = bytes(range(256)) * 8000  # beyond the request body cap too
        response = client.post("/api/v1/jobs", headers=server.headers, files={"bundle": ("b.zip", big)})
        assert response.status_code == 413
        body = (b'--x\r\nContent-Disposition: form-data; name="bundle"; filename="b.zip"\r\n\r\n' + big +
                b"\r\n--x--\r\n")
        chunked = (body[k:k + 65536] for k in range(0, len(body), 65536))  # no Content-Length
        response = client.post("/api/v1/jobs", content=chunked,
                               headers={**server.headers, "Content-Type": "multipart/form-data; boundary=x"})
        assert response.status_code == 413 and "upload limit" in response.json()["detail"]
        assert _jobs_left(server) == 0


BAD_SCENES = {
    "negative_duration": ("[simulation]\nduration = -1\n", "simulation.duration"),
    "unknown_key": ("[garment]\ncolour = 'red'\n", "garment.colour"),
    "not_toml": ("[simulation\n", "not valid TOML"),
    "too_long": ("[simulation]\nduration = 61\n", "beyond this server's limit of 60 s"),
    "outside": ('[garment]\npattern = "../../etc/skirt.dxf"\n', "garment.pattern: names a file outside"),
    "absolute": ('[avatar]\nsource = "/etc/body.obj"\n', "avatar.source: names a file outside"),
    "material": ('[materials]\ndefault = "no-such-cloth"\n', "materials.default"),
}


@pytest.mark.parametrize("case", list(BAD_SCENES))
def test_a_malformed_scene_is_a_400_naming_the_key(api: Server, case: str):
    text, key = BAD_SCENES[case]
    response = api.submit({"scene.toml": text})
    assert response.status_code == 400, response.text
    detail = response.json()["detail"]
    assert key in detail and "\n" not in detail
    assert "scene.toml" in detail and str(api.app.state.config.data) not in detail
    assert _jobs_left(api) == 0


def test_a_missing_scene_file_is_named(api: Server):
    response = api.submit({"scene.toml": SKIRT}, scene="dress.toml")
    assert response.status_code == 400
    assert "dress.toml" in response.json()["detail"]
    assert api.submit({"scene.toml": SKIRT}, scene="../scene.toml").status_code == 400


def test_jobs_are_listed_newest_first_in_pages(api: Server):
    ids = [api.submit(label=f"job {k}").json()["id"] for k in range(3)]
    page = api.client.get("/api/v1/jobs", headers=api.headers, params={"limit": 2}).json()
    assert page["total"] == 3
    assert [j["id"] for j in page["jobs"]] == ids[::-1][:2]
    rest = api.client.get("/api/v1/jobs", headers=api.headers, params={"offset": 2}).json()
    assert [j["id"] for j in rest["jobs"]] == ids[:1]
    assert rest["jobs"][0]["label"] == "job 0" and rest["jobs"][0]["created"].endswith("Z")
    response = api.client.get("/api/v1/jobs", headers=api.headers, params={"limit": 0})
    assert response.status_code == 422 and "limit" in response.json()["detail"]


def _batch(api: Server, variants: str):
    return api.client.post("/api/v1/jobs/batch", headers=api.headers, data={"variants": variants},
                           files={"bundle": ("b.zip", make_bundle({"scene.toml": SKIRT}))})


def test_a_batch_makes_one_checked_job_per_variant(api: Server):
    variants = ('[{"label": "denim", "set": {"materials.default": "denim"}},'
                ' {"label": "bust 96", "set": {"avatar.measurements.bust": 0.96}}]')
    response = _batch(api, variants)
    assert response.status_code == 201, response.text
    jobs = response.json()["jobs"]
    assert [j["label"] for j in jobs] == ["denim", "bust 96"]
    folders = api.app.state.config.jobs_folder
    scenes = [load_scene(folders / j["id"] / "bundle" / "scene.toml") for j in jobs]
    assert scenes[0].materials.default == "denim" and scenes[0].avatar.measurements is None
    assert scenes[1].avatar.measurements.bust == 0.96 and scenes[1].materials.default == "cotton-shirting"
    assert scenes[1].garment.spacing == 0.1


@pytest.mark.parametrize(("variants", "message"), [
    ('[{"label": "ok", "set": {}}, {"label": "bad", "set": {"avatar.measurements.bust": 9}}]',
     "variant 'bad': avatar.measurements.bust"),
    ('[{"label": "x", "set": {"materials.default": "no-such-cloth"}}]', "materials.default"),
    ('[{"label": "x", "set": {"simulation.duration.value": 1}}]', "simulation.duration"),
    ('{"label": "x"}', "variants"),
    ("[]", "variants"),
])
def test_a_bad_variant_refuses_the_whole_batch(api: Server, variants: str, message: str):
    response = _batch(api, variants)
    assert response.status_code == 400, response.text
    assert message in response.json()["detail"]
    assert _jobs_left(api) == 0


def test_cancel_and_delete(api: Server):
    job = api.submit().json()
    cancelled = api.client.post(f"/api/v1/jobs/{job['id']}/cancel", headers=api.headers).json()
    assert cancelled["status"] == "cancelled" and cancelled["finished"]
    assert api.client.post(f"/api/v1/jobs/{job['id']}/cancel", headers=api.headers).json()["status"] == \
        "cancelled"
    assert api.client.delete(f"/api/v1/jobs/{job['id']}", headers=api.headers).status_code == 204
    assert api.client.get(f"/api/v1/jobs/{job['id']}", headers=api.headers).status_code == 404
    assert _jobs_left(api) == 0


def test_file_names_cannot_leave_the_job(api: Server):
    job = api.submit().json()
    for name in ("..%2F..%2Fjobs.sqlite", "%2E%2E", ".scene.trj.part", "summary.json"):
        response = api.client.get(f"/api/v1/jobs/{job['id']}/files/{name}", headers=api.headers)
        assert response.status_code == 404, name


def test_requests_beyond_the_rate_are_429(tmp_path):
    with serve(tmp_path / "data", run_jobs=False, rate=0.01, burst=3) as client:
        token = client.app.state.store.create_token("alice")
        codes = [client.get("/api/v1/jobs", headers={"Authorization": f"Bearer {token}"}).status_code
                 for _ in range(5)]
        assert codes == [200, 200, 200, 429, 429]
        other = client.app.state.store.create_token("bob")
        assert client.get("/api/v1/jobs", headers={"Authorization": f"Bearer {other}"}).status_code == 200


def test_cors_only_for_configured_origins(tmp_path):
    for origins, allowed in (((), None), (("https://shop.example",), "https://shop.example")):
        with serve(tmp_path / f"data{len(origins)}", run_jobs=False, cors_origins=origins) as client:
            response = client.get("/api/v1/health", headers={"Origin": "https://shop.example"})
            assert response.headers.get("access-control-allow-origin") == allowed
            evil = client.get("/api/v1/health", headers={"Origin": "https://evil.example"})
            assert "access-control-allow-origin" not in evil.headers


def test_the_openapi_schema_and_docs_are_served(api: Server):
    schema = api.client.get("/openapi.json").json()
    assert {"/api/v1/jobs", "/api/v1/jobs/batch", "/api/v1/jobs/{job_id}", "/api/v1/jobs/{job_id}/cancel",
            "/api/v1/jobs/{job_id}/files/{name}", "/api/v1/jobs/{job_id}/links"} <= set(schema["paths"])
    assert api.client.get("/docs").status_code == 200


def _stream_messages(api: Server, path: str) -> tuple[list[dict], int | None]:
    """The JSON messages of a frame stream until it closes, and its close code."""
    from starlette.websockets import WebSocketDisconnect

    messages = []
    with api.client.websocket_connect(path) as ws:
        try:
            while True:
                messages.append(ws.receive_json())
        except WebSocketDisconnect as closed:
            return messages, closed.code


def test_the_frame_stream_checks_its_token(api: Server):
    job = api.submit().json()
    other = api.token_for("bob")
    for query, code in ((f"token={other}", 4404), ("token=forged", 4401), ("", 4401),
                        (f"token={api.token}&encoding=png", 4400)):
        messages, closed = _stream_messages(api, f"/api/v1/jobs/{job['id']}/frames?{query}")
        assert closed == code and messages[0]["type"] == "error" and messages[0]["detail"]
    api.client.post(f"/api/v1/jobs/{job['id']}/cancel", headers=api.headers)
    link = api.client.post(f"/api/v1/jobs/{job['id']}/links", headers=api.headers).json()
    messages, closed = _stream_messages(api, f"/api/v1/jobs/{job['id']}/frames?read={link['token']}")
    assert [m["type"] for m in messages] == ["status", "end"] and messages[-1]["status"] == "cancelled"
    assert closed == 1000


@pytest.mark.parametrize(("next_index", "available", "max_behind", "expected"), [
    (0, 10, 100, (0, 0)),  # within the bound: every frame
    (0, 100, 100, (0, 0)),
    (5, 106, 100, (105, 100)),  # beyond: the newest, the rest counted as dropped
    (40, 200, 0, (40, 0)),  # 0: never skip
])
def test_a_lagging_live_viewer_skips_to_the_newest_frame(next_index, available, max_behind, expected):
    assert skip_to_newest(next_index, available, max_behind) == expected
