"""The server with --tls-cert and --tls-key, reached the way other programs reach it:
REST with `curl --cacert`, the stream with the Python `websockets` client (the example
docs/clients/stream.py, given --cafile), and plain HTTP on the TLS port answered 400.

The certificates are made here, at test time, with the `cryptography` package: a CA of
the test's own and a server certificate for 127.0.0.1 signed by it. (rcgen, which the
Rust tests use, is a Rust library: using it from here would take a program built for
the purpose, and the server binary is to carry no such extra command; `cryptography` installs
from a wheel with the other requirements.) curl, websockets and cryptography are
required: a machine without them fails here, it does not skip.
"""

import datetime
import ipaddress
import json
import shutil
import subprocess
import sys

import pytest
import websockets  # noqa: F401  (required: stream.py streams with it)
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from conftest import ADMIN_TOKEN, ROOT, own_server

RECORDING = ROOT / "profiles" / "user-19.1.recording.json"


def _name(common_name):
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def make_certificates(folder):
    """A CA and a server certificate for 127.0.0.1 and localhost signed by it, as PEM
    files in `folder`: (ca.pem, cert.pem, key.pem)."""
    now = datetime.datetime.now(datetime.timezone.utc)
    valid = dict(not_valid_before=now - datetime.timedelta(days=1), not_valid_after=now + datetime.timedelta(days=2))
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca = (
        x509.CertificateBuilder(subject_name=_name("handfit test CA"), issuer_name=_name("handfit test CA"),
                                public_key=ca_key.public_key(), serial_number=x509.random_serial_number(), **valid)
        .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
        .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True, content_commitment=False,
                                     key_encipherment=False, data_encipherment=False, key_agreement=False,
                                     encipher_only=False, decipher_only=False), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (
        x509.CertificateBuilder(subject_name=_name("127.0.0.1"), issuer_name=ca.subject, public_key=key.public_key(),
                                serial_number=x509.random_serial_number(), **valid)
        .add_extension(x509.SubjectAlternativeName([x509.IPAddress(ipaddress.ip_address("127.0.0.1")),
                                                    x509.DNSName("localhost")]), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.ExtendedKeyUsage([x509.oid.ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
        .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    paths = folder / "ca.pem", folder / "cert.pem", folder / "key.pem"
    paths[0].write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    paths[1].write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    paths[2].write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                           serialization.NoEncryption()))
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
