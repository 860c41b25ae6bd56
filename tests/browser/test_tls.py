"""The server with --tls-cert and --tls-key, reached the way other programs reach it:
REST with `curl --cacert`, the stream with the Python `websockets` client (the example
docs/clients/stream.py, given --cafile), and plain HTTP on the TLS port answered 400.

The certificates are made here, at test time, by `handfit cert` (rcgen, as in the Rust
tests): a CA of its own and a server certificate for 127.0.0.1 and localhost signed by
it. curl and websockets are required: a machine without them fails here, it does not
skip.
"""

import json
import shutil
import subprocess
import sys

import pytest
import websockets  # noqa: F401  (required: stream.py streams with it)

from conftest import ADMIN_TOKEN, ROOT, binary, own_server

RECORDING = ROOT / "profiles" / "user-19.1.recording.json"


def make_certificates(folder):
    """`handfit cert`'s CA and server certificate for 127.0.0.1 and localhost, in
    `folder`: (ca.pem, cert.pem, key.pem)."""
    proc = subprocess.run([binary(), "cert", "--out", str(folder), "--host", "127.0.0.1,localhost", "--days", "2"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    paths = folder / "ca.pem", folder / "cert.pem", folder / "key.pem"
    assert all(p.is_file() for p in paths), proc.stdout
    assert f"--tls-cert {paths[1]} --tls-key {paths[2]}" in proc.stdout, proc.stdout
    # The key is its owner's alone; and a second run does not replace the files.
    assert paths[2].stat().st_mode & 0o077 == 0, oct(paths[2].stat().st_mode)
    again = subprocess.run([binary(), "cert", "--out", str(folder)], capture_output=True, text=True, timeout=60)
    assert again.returncode != 0 and "--force" in again.stderr, again.stderr
    return paths


def curl(*args, data=None):
    """(status, body) of a curl request; curl itself must succeed."""
    assert shutil.which("curl"), "curl is required (apt-get install curl)"
    cmd = ["curl", "-sS", "--max-time", "30", "-o", "-", "-w", "\n%{http_code}", *args]
    if data is not None:
        cmd += ["-H", "Content-Type: application/json", "--data-binary", json.dumps(data)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, f"{cmd}: {proc.stderr}"
    body, _, status = proc.stdout.rpartition("\n")
    return int(status), body


@pytest.fixture(scope="module")
def tls_server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tls")
    ca, cert, key = make_certificates(folder)
    with own_server("--tls-cert", str(cert), "--tls-key", str(key)) as s:
        assert s.url.startswith("https://127.0.0.1:"), s.url
        yield s, ca


def test_rest_over_https_with_curl_cacert(tls_server):
    server, ca = tls_server
    status, body = curl("--cacert", str(ca), f"{server.url}/healthz")
    assert status == 200 and json.loads(body) == {"status": "ok"}, body
    # Without the CA, curl refuses the server's certificate.
    proc = subprocess.run(["curl", "-sS", "--max-time", "30", f"{server.url}/healthz"], capture_output=True, text=True)
    assert proc.returncode == 60, proc.stderr  # CURLE_PEER_FAILED_VERIFICATION
    # Plain HTTP to the TLS port: 400, saying which URL to use.
    plain = server.url.replace("https://", "http://")
    status, body = curl(f"{plain}/healthz")
    assert status == 400 and "speaks HTTPS" in body and f"{server.url}/" in body, body


def test_stream_over_wss_with_the_python_websockets_client(tls_server, tmp_path):
    server, ca = tls_server
    auth = ["-H", f"Authorization: Bearer {ADMIN_TOKEN}"]
    fist = json.loads(RECORDING.read_text())["fist"]
    status, body = curl("--cacert", str(ca), *auth, f"{server.url}/v1/calibrations",
                        data={"user": "tls-client", "fist": fist})
    assert status == 201, body
    cal = json.loads(body)

    limit = 200
    out = tmp_path / "answers.jsonl"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "clients" / "stream.py"), server.url, cal["id"], str(RECORDING),
         "--limit", str(limit), "--rate", "400", "--answers", str(out), "--cafile", str(ca)],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["frames"] == limit and summary["errors"] == 0 and summary["reconnects"] == 0, summary
    answers = [json.loads(line) for line in out.read_text().splitlines()]

    # The same frames estimated over REST give the same angles.
    frames = [f for trials in json.loads(RECORDING.read_text())["motions"].values() for trial in trials for f in trial]
    status, body = curl("--cacert", str(ca), *auth, f"{server.url}/v1/calibrations/{cal['id']}/estimate",
                        data={"frames": [f["s"] for f in frames[:limit]]})
    assert status == 200, body
    expected = json.loads(body)["estimates"]
    assert len(answers) == len(expected) == limit
    for i, (a, e) in enumerate(zip(answers, expected)):
        assert a.get("seq") == i, a
        assert a["angles"] == e["angles"], f"frame {i}: {a} != {e}"

    # Without the CA the client refuses the server rather than streaming in the clear.
    proc = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "clients" / "stream.py"), server.url, cal["id"], str(RECORDING),
         "--limit", "5"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode != 0 and "CERTIFICATE_VERIFY_FAILED" in proc.stderr, proc.stderr
