"""Harness of the browser tests: a handfit server of their own, a static server for the
client-example page, headless Chromium through chromedriver, and checks that the pages
log no console errors.

The server is the binary in HANDFIT_BIN, started on free ports with a scratch database
and the built-in base persons. With HANDFIT_TEST_URL (and HANDFIT_TEST_ADMIN_TOKEN) the
tests run against a server started elsewhere instead (a container, replicas behind a
proxy). Its --allowed-origins must hold the client page's origin,
HANDFIT_TEST_CLIENT_ORIGIN (for example http://127.0.0.1:18089; the panel's own origin
needs no listing), and
it should be fresh: the tests add and delete their own records but expect the built-in
base persons.
"""

import contextlib
import http.server
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from selenium import webdriver
from selenium.common.exceptions import StaleElementReferenceException
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import WebDriverWait

ROOT = Path(__file__).resolve().parents[2]
SCREENSHOTS = Path(os.environ.get("HANDFIT_SCREENSHOTS", ROOT / "docs" / "screenshots"))
ADMIN_TOKEN = "browser-admin-token"


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """A handfit server: its URL, admin token, and plain HTTP calls to its REST API."""

    def __init__(self, url, token, log=None):
        self.url = url.rstrip("/")
        self.token = token
        self.log = log

    def call(self, method, path, body=None, token="admin", headers=None):
        """(status, parsed JSON or text, headers) of a request; never raises on 4xx/5xx."""
        data = None
        h = {"Accept": "application/json", **(headers or {})}
        if token == "admin":
            token = self.token
        if token:
            h["Authorization"] = f"Bearer {token}"
        if body is not None:
            data = body if isinstance(body, bytes) else json.dumps(body).encode()
            h["Content-Type"] = "application/json"
        req = urllib.request.Request(self.url + path, data=data, method=method, headers=h)
        try:
            with urllib.request.urlopen(req, timeout=30) as res:
                status, raw, rh = res.status, res.read(), res.headers
        except urllib.error.HTTPError as e:
            status, raw, rh = e.code, e.read(), e.headers
        text = raw.decode()
        ctype = rh.get("Content-Type", "")
        return status, (json.loads(text) if "json" in ctype and text else text), rh

    def ok(self, method, path, body=None, status=(200, 201, 204)):
        s, b, _ = self.call(method, path, body)
        assert s in status, f"{method} {path}: {s} {b}"
        return b


def _wait_listening(proc, timeout=20):
    deadline = time.time() + timeout
    while time.time() < deadline:
        line = proc.stdout.readline()
        if not line:
            if proc.poll() is not None:
                raise RuntimeError(f"handfit exited with {proc.returncode}")
            continue
        m = re.search(r"handfit listening on (https?://\S+)", line)
        if m:
            return m.group(1)
    raise RuntimeError("handfit did not say it was listening")


@pytest.fixture(scope="session")
def client_origin():
    return os.environ.get("HANDFIT_TEST_CLIENT_ORIGIN", f"http://127.0.0.1:{free_port()}")


def binary():
    """The handfit binary the suite runs: HANDFIT_BIN, or the debug build."""
    return os.environ.get("HANDFIT_BIN", str(ROOT / "target" / "debug" / "handfit"))


@contextlib.contextmanager
def own_server(*args):
    """A handfit server of the tests' own: free port, scratch database, the built-in
    base persons, and these extra `serve` flags (`{own}` stands for its own origin)."""
    scratch = Path(tempfile.mkdtemp(prefix="handfit-browser-"))
    port = free_port()
    own = f"http://127.0.0.1:{port}"
    log = open(scratch / "server.log", "w")
    proc = subprocess.Popen(
        [
            binary(), "serve",
            "--addr", f"127.0.0.1:{port}",
            "--database-url", f"sqlite://{scratch / 'handfit.db'}",
            "--admin-token", ADMIN_TOKEN,
            # One client driving the panel at machine speed: the per-client rate
            # limits (checked by tests/it/limits.rs) are off.
            "--fit-rate", "0", "--estimate-rate", "0",
            *(a.replace("{own}", own) for a in args),
        ],
        stdout=subprocess.PIPE, stderr=log, text=True, cwd=scratch,
    )
    try:
        url = _wait_listening(proc)
        yield Server(url, ADMIN_TOKEN, log=scratch / "server.log")
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()
        if os.environ.get("HANDFIT_KEEP_SCRATCH"):
            print(f"server scratch kept in {scratch}", file=sys.stderr)
        else:
            shutil.rmtree(scratch, ignore_errors=True)


@pytest.fixture(scope="session")
def server(client_origin):
    outside = os.environ.get("HANDFIT_TEST_URL")
    if outside:
        yield Server(outside, os.environ["HANDFIT_TEST_ADMIN_TOKEN"])
        return
    # The client example's page is another origin; the panel's own needs no listing.
    with own_server("--allowed-origins", client_origin) as s:
        yield s


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture(scope="session")
def client_page(client_origin):
    """Serves docs/clients/ and the test page on the client origin (another origin than
    the server's, as a web app of one's own would be)."""
    site = Path(tempfile.mkdtemp(prefix="handfit-client-site-"))
    shutil.copytree(ROOT / "docs" / "clients", site / "clients")
    shutil.copy(Path(__file__).parent / "client.html", site / "client.html")
    port = int(client_origin.rsplit(":", 1)[1])
    handler = lambda *a, **k: _Quiet(*a, directory=str(site), **k)  # noqa: E731
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", port), handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    yield client_origin
    httpd.shutdown()
    shutil.rmtree(site, ignore_errors=True)


@pytest.fixture(scope="session")
def driver():
    opts = webdriver.ChromeOptions()
    opts.binary_location = os.environ.get("CHROMIUM", "/usr/bin/chromium")
    for a in ["--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1280,900", "--lang=en-US"]:
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    service = Service(os.environ.get("CHROMEDRIVER", "/usr/bin/chromedriver"))
    d = webdriver.Chrome(service=service, options=opts)
    d.set_script_timeout(60)
    yield d
    d.quit()


class Console:
    """Browser console entries since the last check. JavaScript errors, CSP violations
    and failed loads are errors, except refusals a test provokes on purpose and names."""

    def __init__(self, driver):
        self.driver = driver
        self.allowed = []
        self.allowed_text = []

    def allow(self, url_part, status):
        """A failed load of a URL containing url_part with this status is expected."""
        self.allowed.append((url_part, status))

    def allow_text(self, part):
        """Any entry containing part is expected (a refusal the browser reports itself)."""
        self.allowed_text.append(part)

    def errors(self):
        out = []
        for e in self.driver.get_log("browser"):
            if e["level"] != "SEVERE":
                continue
            msg = e["message"]
            if any(part in msg for part in self.allowed_text):
                continue
            if e.get("source") == "network" and any(
                part in msg and f"status of {status}" in msg for part, status in self.allowed
            ):
                continue
            out.append(msg)
        return out


@pytest.fixture
def console(driver):
    c = Console(driver)
    c.errors()  # drop what earlier tests left
    yield c
    errors = c.errors()
    assert not errors, f"console errors: {errors}"


def shot(driver, name):
    """A screenshot of the whole page (up to 2400 px tall) into docs/screenshots/: the
    window is made as tall as the page for it, then put back."""
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    size = driver.get_window_size()
    height = driver.execute_script("return Math.min(2400, document.documentElement.scrollHeight)")
    inner = driver.execute_script("return window.innerHeight")
    driver.set_window_size(size["width"], height + size["height"] - inner)
    try:
        driver.save_screenshot(str(SCREENSHOTS / f"{name}.png"))
    finally:
        driver.set_window_size(size["width"], size["height"])


def wait(driver, cond, timeout=20, what="condition"):
    """Waits until cond(driver) is truthy; a page that redraws an element while it is
    being read just makes the wait look again."""
    return WebDriverWait(driver, timeout, ignored_exceptions=(StaleElementReferenceException,)).until(
        lambda d: cond(d), message=f"waited {timeout}s for {what}"
    )


def text_of(driver, css):
    return driver.find_element(By.CSS_SELECTOR, css).text
