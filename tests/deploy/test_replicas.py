"""Fault tests of the replicated deployment (deploy/compose.yaml: three handfit replicas
on one PostgreSQL server behind haproxy), driven with Docker Compose, as pytest cases.

One stack is brought up for the module (the `stack` fixture) and every case runs on
it, in this order, each bounded in time and starting by putting the stack right again
(every replica and PostgreSQL running and connected, three replicas in the balancer):

  test_cross    a calibration made through any replica streams through every other; a
                base person added through one replica is used by the next calibration
                made through another, and once deleted through a third, by none; a
                calibration deleted through one replica is refused by another that had
                it prepared; a stream ticket from one replica opens a stream on another
  test_revoke   a client token made through one replica works on all three; revoked
                through another replica than the one holding its stream, it is refused
                by all three on the next request, and its stream is closed with 4001,
                within 2 s of the revocation
  test_kill     `docker kill` of the replica holding the most sessions, under
                `handfit load --reconnect` through the balancer and writes made on that
                replica: every session it held is open again within 2 s through
                another, no other session drops, no frame fails but those in flight,
                and every write it acknowledged is there afterwards; writes sent with
                an Idempotency-Key and retried until answered leave exactly one
                calibration per key
  test_rolling  every replica restarted in turn (SIGTERM, start, back in the balancer)
                under `handfit load --reconnect` and HTTP reads and writes through the
                balancer: nothing fails but the frames in flight at each drop, reported
  test_pg_cut   PostgreSQL cut off from one replica (`docker network disconnect`): its
                /readyz fails within 5 s, the balancer stops giving it new connections,
                its live sessions go on streaming, its writes answer 503 problem+json
                within 10 s; connected again, it is ready, takes writes and has lost
                nothing
  test_pg_kill  PostgreSQL killed and started again: every replica is unready meanwhile
                and ready again afterwards without a restart of its own; writes made
                before are there, writes after succeed, live sessions go on; keyed
                writes retried through it leave exactly one calibration per key
  test_load     `handfit load` against one replica directly, through the balancer to
                that one replica, and through the balancer to three: figures; nothing
                may be lost

The load clients run in a container on the replicas' network (the handfit image has the
tools), so no published port sits in their path; the checks reach each replica with
`docker exec` and the balancer on 127.0.0.1.

Usage (from the repository root):
  python3 -m pytest -q tests/deploy/test_replicas.py                  # every case
  python3 -m pytest -q tests/deploy/test_replicas.py::test_kill       # one of them
  python3 -m pytest -q -s tests/deploy/test_replicas.py               # each check as it passes
Each check is printed as `ok ...` (shown with -s, or under a failure); the figures
measured are printed in a `figures` section at the end, before pytest's closing line.
Needs: a Docker engine, docker-compose (or `docker compose`), the images of
deploy/images.sh and the handfit image (HANDFIT_IMAGE, default handfit:test, from
deploy/build-image.sh or tests/deploy/container.sh), python3 with pytest.
Environment: HANDFIT_REPLICAS_STAND_IN=sqlite puts the replicas on one SQLite file
(compose.sqlite.yaml) instead of PostgreSQL, and skips test_pg_cut and test_pg_kill;
HANDFIT_REPLICAS_TEST_TIMEOUT (seconds for the whole run, setting up included, default
900); HANDFIT_LOAD_SESSIONS (default 200) and HANDFIT_LOAD_SECONDS (default 15) size
test_load. Everything it makes (containers, networks, volumes) is removed at the end,
and a run that leaves anything behind fails.
"""

import json
import os
import re
import secrets
import signal
import socket
import subprocess
import threading
import time
import urllib.error
import urllib.request
from contextlib import contextmanager

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# HANDFIT_REPLICAS_STAND_IN=sqlite: the replicas on one SQLite file instead of PostgreSQL.
STAND_IN = os.environ.get("HANDFIT_REPLICAS_STAND_IN") or None
needs_postgres = pytest.mark.skipif(STAND_IN is not None,
                                    reason="needs PostgreSQL; the replicas share an SQLite file here")
# Seconds each case may take, setting the stack right before it included.
LIMITS = {"cross": 120, "revoke": 90, "kill": 120, "rolling": 150, "pg-cut": 150, "pg-kill": 150, "load": 240}
SETUP_LIMIT = 180
# A write refused for a lost database must come back within this (the store gives up
# on an operation after 8 s).
WRITE_LIMIT_S = 10.0
# A session dropped by a killed replica must be open again within this.
REOPEN_LIMIT_MS = 2000.0


# Container names are printed without the project's prefix (handfit_1, postgres_1).
PREFIX = []


def unprefixed(msg):
    for p in PREFIX:
        msg = msg.replace(p, "")
    return msg


def log(msg):
    print(unprefixed(msg), flush=True)


class CaseFailed(Exception):
    pass


class OutOfTime(Exception):
    pass


def now_ms():
    return time.time() * 1000.0


def run(cmd, timeout=60, check=True, input=None):
    """Runs a command; its standard output. A failure says what it printed."""
    try:
        p = subprocess.run(cmd, input=input, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise CaseFailed(f"{' '.join(cmd[:4])} ... did not finish in {timeout} s")
    if check and p.returncode != 0:
        raise CaseFailed(f"{' '.join(cmd[:6])} ... exited {p.returncode}: {p.stderr.strip()[-800:]}")
    return p.stdout


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def recording_fist(user):
    """The first ten fist frames of a bundled demonstration user (profiles/user-*.recording.json)."""
    with open(os.path.join(REPO, "profiles", f"{user}.recording.json")) as f:
        return json.load(f)["fist"][:10]


def bundled_profile_as(name, h):
    """A bundled base person's profile under another name and hand size: the same
    motions as every other base person, so every mode can use it."""
    with open(os.path.join(REPO, "profiles", "synthetic-21.9.profile.json")) as f:
        profile = json.load(f)
    profile["name"], profile["hand_size_cm"] = name, h
    return profile


class Resp:
    def __init__(self, status, ctype, body, seconds, headers=None):
        self.status, self.ctype, self.body, self.seconds = status, ctype, body, seconds
        self.headers = headers or {}

    def json(self):
        try:
            return json.loads(self.body)
        except ValueError:
            raise CaseFailed(f"not JSON (status {self.status}): {self.body[:300]}")

    def __repr__(self):
        return f"{self.status} {self.ctype} in {self.seconds:.2f} s: {self.body[:200]}"


class Stack:
    def __init__(self, stand_in):
        self.stand_in = stand_in
        self.project = f"handfit-replicas-{os.getpid()}"
        self.image = os.environ.get("HANDFIT_IMAGE", "handfit:test")
        self.token = "admin-" + secrets.token_hex(12)
        self.port = free_port()
        self.status_port = free_port()
        self.env = dict(
            os.environ,
            HANDFIT_IMAGE=self.image,
            HANDFIT_DB_PASSWORD="db" + secrets.token_hex(12),
            HANDFIT_ADMIN_TOKEN=self.token,
            HANDFIT_PORT=str(self.port),
            HANDFIT_STATUS_PORT=str(self.status_port),
        )
        files = ["-f", os.path.join(REPO, "deploy", "compose.yaml")]
        if stand_in == "sqlite":
            files += ["-f", os.path.join(REPO, "deploy", "compose.sqlite.yaml")]
        # The writers create calibrations as fast as they can: the model-fit limit off.
        files += ["-f", os.path.join(REPO, "tests", "deploy", "compose.unlimited.yaml")]
        probe = subprocess.run(["docker", "compose", "version"], capture_output=True)
        base = ["docker", "compose"] if probe.returncode == 0 else ["docker-compose"]
        self.compose_cmd = base + ["-p", self.project] + files
        self.front = f"{self.project}_front"
        self.back = f"{self.project}_back"
        self.clients = 0

    # ----- compose and containers -----

    def compose(self, *args, timeout=120):
        try:
            p = subprocess.run(self.compose_cmd + list(args), env=self.env, capture_output=True,
                               text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise CaseFailed(f"compose {' '.join(args)} did not finish in {timeout} s")
        if p.returncode != 0:
            raise CaseFailed(f"compose {' '.join(args)} failed: {p.stderr.strip()[-1500:]}")
        return p.stdout

    def containers(self, service):
        out = run(["docker", "ps", "-a", "--filter", f"label=com.docker.compose.project={self.project}",
                   "--filter", f"label=com.docker.compose.service={service}", "--format", "{{.Names}}"])
        return sorted(out.split())

    def replicas(self):
        return self.containers("handfit")

    def postgres(self):
        return self.containers("postgres")[0]

    def inspect(self, container, fmt):
        return run(["docker", "inspect", "-f", fmt, container]).strip()

    def front_ip(self, container):
        return self.inspect(container, '{{with index .NetworkSettings.Networks "%s"}}{{.IPAddress}}{{end}}' % self.front)

    def running(self, container):
        return self.inspect(container, "{{.State.Running}}") == "true"

    def down(self):
        """Removes everything the run made; what is left behind, if anything."""
        label = f"label=com.docker.compose.project={self.project}"
        ours = subprocess.run(["docker", "ps", "-aq", "--filter", label], capture_output=True, text=True).stdout.split()
        # The volumes of its containers, anonymous ones (/data of the image) included.
        mounted = set()
        if ours:
            out = subprocess.run(["docker", "inspect", "-f", "{{range .Mounts}}{{.Name}} {{end}}", *ours],
                                 capture_output=True, text=True).stdout
            mounted = {v for v in out.split() if v}
        subprocess.run(["docker", "rm", "-f", "-v"] + self.client_names(), capture_output=True, timeout=60)
        subprocess.run(self.compose_cmd + ["down", "-v", "-t", "5", "--remove-orphans"], env=self.env,
                       capture_output=True, timeout=120)
        left = [f"volume {v}" for v in sorted(mounted)
                if subprocess.run(["docker", "volume", "inspect", v], capture_output=True).returncode == 0]
        for kind, extra in (("container", ["ps", "-a"]), ("network", ["network", "ls"]), ("volume", ["volume", "ls"])):
            out = subprocess.run(["docker", *extra, "-q", "--filter", label], capture_output=True, text=True).stdout
            left += [f"{kind} {x}" for x in out.split() if f"{kind} {x}" not in left]
        return left

    def client_names(self):
        out = subprocess.run(["docker", "ps", "-aq", "--filter", f"label=org.handfit.test={self.project}"],
                             capture_output=True, text=True).stdout
        return out.split()

    def logs_tail(self):
        p = subprocess.run(self.compose_cmd + ["logs", "--no-color", "--tail", "8"], env=self.env, capture_output=True,
                           text=True, timeout=60)
        return unprefixed("\n".join("    " + line[:300] for line in p.stdout.splitlines()[-40:]))

    # ----- HTTP -----

    def balancer(self, method, path, body=None, auth=True, timeout=10, headers=None):
        """A request through the balancer, from this host."""
        headers = {"Content-Type": "application/json", **(headers or {})}
        if auth:
            headers["Authorization"] = f"Bearer {self.token}"
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(f"http://127.0.0.1:{self.port}{path}", data=data, method=method,
                                     headers=headers)
        t0 = time.monotonic()
        try:
            with urllib.request.urlopen(req, timeout=timeout) as r:
                return Resp(r.status, r.headers.get("Content-Type", ""), r.read().decode(),
                            time.monotonic() - t0, dict(r.headers))
        except urllib.error.HTTPError as e:
            return Resp(e.code, e.headers.get("Content-Type", ""), e.read().decode(), time.monotonic() - t0,
                        dict(e.headers))

    def on(self, container, method, path, body=None, auth=True, timeout=10, headers=()):
        """A request made inside a replica's container to itself (curl on 127.0.0.1)."""
        cmd = ["docker", "exec", "-i", container, "curl", "-sS", "-m", str(timeout), "-X", method,
               "-w", "\n%{http_code} %{content_type} %{time_total}", "-H", "Content-Type: application/json"]
        if auth:
            cmd += ["-H", f"Authorization: Bearer {self.token}"]
        for h in headers:
            cmd += ["-H", h]
        if body is not None:
            cmd += ["--data-binary", "@-"]
        cmd.append(f"http://127.0.0.1:8080{path}")
        p = subprocess.run(cmd, input=None if body is None else json.dumps(body), capture_output=True,
                           text=True, timeout=timeout + 20)
        text, _, last = p.stdout.rpartition("\n")
        parts = last.split(" ")
        if len(parts) < 3:
            raise CaseFailed(f"{method} {path} on {container}: no answer ({p.stderr.strip()})")
        status = int(parts[0])
        return Resp(status, " ".join(parts[1:-1]), text, float(parts[-1]))

    def ready(self, container):
        return self.on(container, "GET", "/readyz", auth=False, timeout=3).status == 200

    def sessions_open(self, container):
        text = self.on(container, "GET", "/metrics").body
        m = re.search(r"^handfit_sessions_open (\d+)", text, re.M)
        if not m:
            raise CaseFailed(f"no handfit_sessions_open in {container}'s /metrics")
        return int(m.group(1))

    def slots(self):
        """The balancer's replica slots in use: {ip: (status, stot)}."""
        with urllib.request.urlopen(f"http://127.0.0.1:{self.status_port}/;csv", timeout=5) as r:
            lines = r.read().decode().splitlines()
        head = lines[0].lstrip("# ").split(",")
        col = {name: i for i, name in enumerate(head)}
        out = {}
        for line in lines[1:]:
            f = line.split(",")
            if len(f) < len(head) or f[0] != "replicas" or f[1] == "BACKEND" or not f[col["addr"]]:
                continue
            ip = f[col["addr"]].rsplit(":", 1)[0]
            out[ip] = (f[col["status"]], int(f[col["stot"]] or 0))
        return out

    def in_balancer(self, container):
        return self.slots().get(self.front_ip(container), ("gone", 0))[0] == "UP"

    def up_count(self):
        """Replicas fully up (not "UP 1/2", on the way down)."""
        return sum(1 for status, _ in self.slots().values() if status == "UP")

    def in_service(self):
        """Replicas that still get new connections (up, or on the way down)."""
        return sum(1 for status, _ in self.slots().values() if status.startswith("UP"))

    # ----- load clients -----

    def load(self, args, url="http://balancer:8080"):
        """`handfit load ... --json` in a container of its own on the replicas' network."""
        self.clients += 1
        name = f"{self.project}-client-{self.clients}"
        cmd = ["docker", "run", "--rm", "--name", name, "--label", f"org.handfit.test={self.project}",
               "--network", self.front, "--entrypoint", "handfit", self.image, "load", "--url", url, "--json"]
        cmd += [str(a) for a in args]
        return Load(name, subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))


class Load:
    def __init__(self, name, proc):
        self.name, self.proc = name, proc

    def result(self, timeout):
        try:
            out, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.stop()
            raise CaseFailed(f"handfit load did not finish in {timeout} s")
        lines = [line for line in out.splitlines() if line.startswith("{")]
        # No report: the run could not start (a refused calibration, say).
        report = json.loads(lines[-1]) if lines else {"no_report": True}
        report["exit"] = self.proc.returncode
        report["stderr"] = err
        return report

    def stop(self):
        subprocess.run(["docker", "rm", "-f", "-v", self.name], capture_output=True, timeout=30)
        try:
            self.proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


# ----- checks -----

class Checks:
    """Prints each check that holds and each figure measured; a check that does not hold
    fails the case."""

    def __init__(self, figures):
        self.figures = figures

    def ok(self, msg):
        log(f"ok   {msg}")

    def check(self, cond, msg, detail=""):
        if not cond:
            raise CaseFailed(f"{msg}{': ' + detail if detail else ''}")
        self.ok(msg)

    def figure(self, case, text):
        self.figures.append((case, unprefixed(text)))
        log(f"     {text}")


def wait_for(cond, limit, what, poll=0.2):
    """Seconds until cond() held; fails after limit seconds."""
    t0 = time.monotonic()
    while True:
        try:
            if cond():
                return time.monotonic() - t0
        except (CaseFailed, OSError, urllib.error.URLError, subprocess.TimeoutExpired):
            pass
        if time.monotonic() - t0 > limit:
            raise CaseFailed(f"{what}: not within {limit} s")
        time.sleep(poll)


@contextmanager
def time_limit(seconds, what):
    def expired(signum, frame):
        raise OutOfTime(f"{what}: time limit of {seconds} s reached")

    old = signal.signal(signal.SIGALRM, expired)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def load_clean(r, report, what, allow_lost=True):
    """The checks every load run must pass: nothing dropped, reordered or failed, every
    session whole (or reopened), and the frames lost in flight only at drops."""
    if report.get("no_report"):
        raise CaseFailed(f"{what}: handfit load could not run (exit {report['exit']}): {report['stderr'].strip()[-600:]}")
    problems = report["problems"]
    counts = {k: report[k] for k in ["dropped", "reordered", "failed", "broken_sessions"]}
    lost = (report["reconnects"] or {}).get("lost_in_flight", 0)
    whole = report["sent"] == report["answered"] + lost and (allow_lost or lost == 0)
    detail = (f"exit {report['exit']}, {problems}, {counts}, sent {report['sent']}, answered "
              f"{report['answered']}, lost in flight {lost}, first problem: {report['first_problem']}")
    r.check(report["exit"] == 0 and not problems and not any(counts.values()) and whole,
            f"{what}: {report['answered']} frames answered, none dropped, reordered or failed"
            + (f", {lost} lost in flight at drops" if lost else ""), detail)


def describe_load(report):
    lat = report["latency_ms"]
    fmt = lambda v: "-" if v is None else f"{v:.2f}"
    return (f"{report['sessions']} sessions x {report['rate']:g} Hz for {report['seconds']:g} s: "
            f"{report['answered']} answers, {report['frames_per_s']:.0f} frames/s, "
            f"latency ms p50 {fmt(lat[0])}, p99 {fmt(lat[1])}, max {fmt(lat[2])}")


def describe_drops(report):
    s = report["reconnects"]
    if not s:
        return "no reconnect summary"
    f = lambda v: "-" if v is None else f"{v:.0f}"
    return (f"{s['drops']} drops in {s['sessions']} sessions, all {s['reopened']} reopened; "
            f"{s['lost_in_flight']} frames lost in flight, {s['not_sent']} not sent while reconnecting; "
            f"answers stopped for median {f(s['gap_ms_median'])} ms, max {f(s['gap_ms_max'])} ms; "
            f"reopen median {f(s['reopen_ms_median'])} ms, max {f(s['reopen_ms_max'])} ms")


class Writer(threading.Thread):
    """Writes (calibrations) through the balancer, or through one replica from inside it,
    until stopped; keeps the ids acknowledged (201) and every other outcome."""

    def __init__(self, stack, container=None, fist=None):
        super().__init__(daemon=True)
        self.stack, self.container = stack, container
        self.body = {"user": "replicas-writer", "fist": fist or recording_fist("user-19.1")}
        self.acked, self.refused = [], []
        self.done = threading.Event()
        self.proc = None

    def run(self):
        if self.container is None:
            while not self.done.is_set():
                try:
                    r = self.stack.balancer("POST", "/v1/calibrations", self.body, timeout=10)
                    (self.acked if r.status == 201 else self.refused).append(
                        r.json()["id"] if r.status == 201 else f"{r.status}")
                except (OSError, urllib.error.URLError) as e:
                    self.refused.append(type(e).__name__)
                time.sleep(0.02)
            return
        # Inside the replica: a shell loop that prints each answer's status and body, so
        # the writes it acknowledged are known even when it is killed mid-way.
        script = ('while :; do curl -sS -m 5 -o /dev/stdout -w "\\n@@%{http_code}\\n" -X POST '
                  '-H "Content-Type: application/json" -H "Authorization: Bearer $T" '
                  '--data-binary "$BODY" http://127.0.0.1:8080/v1/calibrations; done')
        self.proc = subprocess.Popen(
            ["docker", "exec", "-e", f"T={self.stack.token}", "-e", f"BODY={json.dumps(self.body)}",
             self.container, "bash", "-c", script], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        body = []
        for line in self.proc.stdout:
            if line.startswith("@@"):
                code, text = line[2:].strip(), "".join(body)
                body = []
                if code == "201":
                    self.acked.append(json.loads(text)["id"])
                else:
                    self.refused.append(code)
            else:
                body.append(line)

    def stop(self):
        self.done.set()
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
        self.join(timeout=15)


class KeyedWriter(threading.Thread):
    """Writes calibrations until stopped, each with a key of its own (and a user named
    after it), retried with that key until it is answered 201: through 503s, 408s and
    dropped connections, as the documented clients do. Every key must end with exactly
    one stored calibration.

    Through the balancer by default. With `container`, each write is first sent from
    inside that replica to itself (a shell loop, as `Writer` does), so the replica's
    death cuts writes off mid-way; each write not answered 201 there is retried with
    its key through the balancer, that is on another replica, after the writer stops.
    A retry answered `Idempotent-Replayed: true` found the write the dead replica had
    committed.

    Whether one of the loop's writes is in flight at the kill is chance, so beside the
    loop one keyed write is held open: all of its body but the last byte is sent, and
    `held` is set, then it waits `HOLD_S` (padded with whitespace, the body keeps above
    the server's least body rate that long). A kill after `held` is set cuts it off
    whatever the machine's speed; its key is retried like the others'."""

    RETRY_FOR_S = 60
    HOLD_S = 40

    def __init__(self, stack, container=None):
        super().__init__(daemon=True)
        self.stack, self.container = stack, container
        self.fist = recording_fist("user-19.1")
        self.answered, self.retries, self.unanswered = {}, 0, []
        self.cut_off, self.replayed = [], 0
        self.done = threading.Event()
        self.held = threading.Event()
        self.held_key, self.held_answer = None, None
        self.proc = None

    def body(self, key):
        return {"user": f"keyed-{key}", "fist": self.fist}

    def until_answered(self, key):
        """Sends `key`'s write through the balancer until it is answered 201."""
        t0 = time.monotonic()
        while True:
            try:
                r = self.stack.balancer("POST", "/v1/calibrations", self.body(key), timeout=10,
                                        headers={"Idempotency-Key": key})
                if r.status == 201:
                    self.answered[key] = r.json()["id"]
                    self.replayed += r.headers.get("Idempotent-Replayed") == "true"
                    return
                if r.status not in (503, 408, 429):
                    self.unanswered.append(f"{key}: {r.status} {r.body[:120]}")
                    return
            except (OSError, urllib.error.URLError):
                pass
            if time.monotonic() - t0 > self.RETRY_FOR_S:
                self.unanswered.append(f"{key}: no answer in {self.RETRY_FOR_S} s")
                return
            self.retries += 1
            time.sleep(0.2)

    def run(self):
        if self.container is None:
            while not self.done.is_set():
                self.until_answered(secrets.token_hex(12))
                time.sleep(0.02)
            return
        # Inside the replica: a key drawn per write, printed before the write is sent,
        # then the answer's status and body; a write whose status never came was cut off.
        # The held write, in the background, prints its key once all but its body's last
        # byte is on its way, and its status if it ever ends.
        body = json.dumps(self.body("KEY"))
        draw = 'head -c 12 /dev/urandom | od -An -tx1 | tr -d " \\n"'
        headers = ('-H "Content-Type: application/json" -H "Authorization: Bearer $T" '
                   '-H "Idempotency-Key: $k"')
        script = (f'exec 3>&1; k=$({draw}); b="${{BODY//KEY/$k}}"; pad=$(printf "%65536s" ""); '
                  f'( {{ printf "%s%s" "${{b%?}}" "$pad"; echo "@@held $k" >&3; sleep {self.HOLD_S}; printf "}}"; }} '
                  f'| curl -sS -m {self.HOLD_S + 20} -o /dev/null -w "@@heldcode %{{http_code}}\\n" -X POST -T - '
                  f'{headers} http://127.0.0.1:8080/v1/calibrations ) &\n'
                  f'while :; do k=$({draw}); echo "@@key $k"; '
                  'curl -sS -m 5 -o /dev/stdout -w "\\n@@%{http_code}\\n" -X POST '
                  f'{headers} '
                  '--data-binary "${BODY//KEY/$k}" http://127.0.0.1:8080/v1/calibrations; done')
        self.proc = subprocess.Popen(
            ["docker", "exec", "-e", f"T={self.stack.token}", "-e", f"BODY={body}",
             self.container, "bash", "-c", script], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        key, lines = None, []
        for line in self.proc.stdout:
            if line.startswith("@@held "):
                self.held_key = line.split()[1]
                self.cut_off.append(self.held_key)
                self.held.set()
            elif line.startswith("@@heldcode "):
                self.held_answer = line.split()[1]
            elif line.startswith("@@key "):
                if key is not None:
                    self.cut_off.append(key)
                key, lines = line.split()[1], []
            elif line.startswith("@@") and key is not None:
                if line[2:].strip() == "201":
                    self.answered[key] = json.loads("".join(lines))["id"]
                else:
                    self.cut_off.append(key)
                key = None
            else:
                lines.append(line)
        if key is not None:
            self.cut_off.append(key)

    def stop(self):
        self.done.set()
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
        self.join(timeout=self.RETRY_FOR_S + 15)
        for key in self.cut_off:
            self.until_answered(key)

    def check(self, checks, case):
        """Exactly one stored calibration per key, the one its answer named."""
        checks.check(not self.unanswered, f"every keyed write was answered 201 in the end", str(self.unanswered[:3]))
        where = f"on {self.container}" if self.container else "through the balancer"
        checks.check(len(self.answered) > 0, f"{len(self.answered)} keyed writes {where}")
        if self.container:
            checks.check(self.held_key is not None and self.held_answer is None,
                         f"the keyed write held open on {self.container} was cut off by the kill, unanswered",
                         f"held key {self.held_key}, answered {self.held_answer}")
            checks.check(len(self.cut_off) > 0, f"{len(self.cut_off)} keyed writes cut off on {self.container}, "
                                                f"retried through the balancer")
        wrong = []
        for key, cid in self.answered.items():
            got = self.stack.balancer("GET", f"/v1/calibrations?user=keyed-{key}")
            ids = [c["id"] for c in got.json()["calibrations"]] if got.status == 200 else [f"status {got.status}"]
            if ids != [cid]:
                wrong.append((key, cid, ids))
        checks.check(not wrong, f"one stored calibration per key, {len(self.answered)} keys, after {self.retries} retries",
                     str(wrong[:3]))
        cut = (f", {len(self.cut_off)} cut off on {self.container} and retried elsewhere "
               f"({self.replayed} answered as replays of what it had stored)") if self.container else ""
        checks.figure(case, f"keyed writes {where}: {len(self.answered)} keys, {self.retries} attempts refused or dropped "
                            f"and sent again{cut}, "
                            f"one stored calibration each (no duplicate, none lost)")


# ----- restoring the stack between cases -----

def whole(stack, limit=60):
    """Every replica and PostgreSQL running and connected, three replicas up in the
    balancer; seconds it took."""
    t0 = time.monotonic()
    pg = stack.postgres()
    if not stack.running(pg):
        run(["docker", "start", pg])
    for c in stack.replicas():
        nets = stack.inspect(c, "{{range $k, $v := .NetworkSettings.Networks}}{{$k}} {{end}}").split()
        if stack.back not in nets:
            run(["docker", "network", "connect", stack.back, c])
        if not stack.running(c):
            run(["docker", "start", c])
    wait_for(lambda: stack.inspect(pg, "{{.State.Health.Status}}") == "healthy", limit, "PostgreSQL healthy")
    wait_for(lambda: len(stack.replicas()) == 3 and stack.up_count() == 3, limit, "three replicas up in the balancer")
    return time.monotonic() - t0


# ----- the stack and the cases' bounds -----

@pytest.fixture(scope="module")
def stack():
    """The Compose stack every case runs on: up before the first case, removed after the
    last, and nothing of it may be left then."""
    stand_in = STAND_IN
    if stand_in not in (None, "sqlite"):
        pytest.fail(f"HANDFIT_REPLICAS_STAND_IN takes: sqlite (not {stand_in!r})", pytrace=False)
    total_limit = int(os.environ.get("HANDFIT_REPLICAS_TEST_TIMEOUT", "900"))
    s = Stack(stand_in)
    s.total_limit, s.deadline = total_limit, time.monotonic() + total_limit
    PREFIX.extend([s.project + "_", s.project + "-"])

    # SIGTERM as Ctrl-C: pytest stops and still tears the stack down.
    def stop(signum, frame):
        raise KeyboardInterrupt(f"stopped by signal {signum}")

    old_term = signal.signal(signal.SIGTERM, stop)
    set_up = False
    try:
        log(f"== stack {s.project}: image {s.image}, "
            f"{'one SQLite file (stand-in)' if stand_in else 'PostgreSQL'}; balancer on 127.0.0.1:{s.port}")
        try:
            with time_limit(SETUP_LIMIT, "setting up"):
                t0 = time.monotonic()
                s.compose("up", "-d", timeout=SETUP_LIMIT)
                wait_for(lambda: s.up_count() == 3, 60, "three replicas up in the balancer")
                log(f"ok   compose up: PostgreSQL, 3 replicas and the balancer in {time.monotonic() - t0:.1f} s")
        except Exception:
            log("FAIL setting up; the stack's last log lines:")
            log(s.logs_tail())
            raise
        set_up = True
        yield s
    finally:
        left = s.down()
        signal.signal(signal.SIGTERM, old_term)
        if not left:
            log("ok   clean-up: no container, network or volume of the run is left")
        else:
            log(f"FAIL clean-up: left behind {left}")
            # After a failed setup its own error is the one to report.
            if set_up:
                pytest.fail(f"clean-up: left behind {left}", pytrace=False)


@pytest.fixture
def checks(figures):
    return Checks(figures)


@pytest.fixture(autouse=True)
def bounded(request, stack):
    """Each case within its time limit (LIMITS, and what is left of the whole run's), the
    load clients it started removed afterwards."""
    case = request.node.originalname.removeprefix("test_").replace("_", "-")
    limit = min(LIMITS[case], int(stack.deadline - time.monotonic()))
    if limit <= 0:
        pytest.fail(f"{case}: no time left of the run's {stack.total_limit} s", pytrace=False)
    log(f"== {case} (at most {limit} s)")
    t0 = time.monotonic()
    try:
        with time_limit(limit, case):
            yield
    finally:
        log(f"== {case}: {time.monotonic() - t0:.1f} s")
        for name in stack.client_names():
            subprocess.run(["docker", "rm", "-f", "-v", name], capture_output=True, timeout=30)


# ----- the cases -----

def test_cross(stack, checks):
    whole(stack)
    reps = stack.replicas()
    # Every replica prepares a calibration first, so each has its caches filled.
    for c in reps:
        resp = stack.on(c, "POST", "/v1/calibrations", {"user": "warm", "fist": recording_fist("user-19.1")})
        checks.check(resp.status == 201, f"a calibration through {c}", repr(resp))
    for maker in reps:
        cal = stack.on(maker, "POST", "/v1/calibrations", {"user": f"made-on-{maker}", "fist": recording_fist("user-17.6")})
        checks.check(cal.status == 201, f"calibration made through {maker}", repr(cal))
        cid = cal.json()["id"]
        for other in reps:
            if other == maker:
                continue
            rep = stack.load(["--calibration", cid, "--sessions", "2", "--rate", "100", "--seconds", "1"],
                             url=f"http://{other}:8080").result(60)
            load_clean(checks, rep, f"streamed through {other}", allow_lost=False)
            checks.check(rep["answered"] >= 150, f"at least 150 frames through {other}", str(rep["answered"]))
    a, b, c = reps
    # An adaptive calibration lists every base person it was made from, with a weight.
    warm = lambda x: [u["hand_size_cm"] for u in stack.on(x, "POST", "/v1/calibrations", {
        "user": "bracket", "fist": recording_fist("user-19.1"), "mode": "adaptive"}).json()["base_persons"]]
    before = warm(b)
    checks.check(24.0 not in before, f"{b} calibrates from {before}")
    added = stack.on(a, "POST", "/v1/base-persons", {"profile": bundled_profile_as("replicas-24", 24.0)})
    checks.check(added.status == 201, f"base person of 24.0 cm added through {a}", repr(added))
    bid = added.json()["id"]
    used = warm(b)
    checks.check(24.0 in used, f"{b}'s next calibration uses it: {used}")
    fixed = stack.on(c, "POST", "/v1/calibrations", {"user": "fixed", "fist": recording_fist("user-19.1"), "mode": {"fixed": bid}})
    checks.check(fixed.status == 201 and fixed.json()["base_persons"][0]["id"] == bid,
            f"{c} calibrates on it by id", repr(fixed))
    gone = stack.on(c, "DELETE", f"/v1/base-persons/{bid}")
    checks.check(gone.status == 204, f"deleted through {c}", repr(gone))
    for x in (a, b):
        used = warm(x)
        checks.check(24.0 not in used, f"{x}'s next calibration no longer uses it: {used}")
        refused = stack.on(x, "POST", "/v1/calibrations", {"user": "fixed", "fist": recording_fist("user-19.1"), "mode": {"fixed": bid}})
        checks.check(refused.status == 404 and "problem+json" in refused.ctype,
                f"{x} refuses a calibration on it by id: 404 problem+json", repr(refused))
    # A calibration prepared by b (streamed), deleted through a: b's streams refuse it.
    cid = stack.on(a, "POST", "/v1/calibrations", {"user": "doomed", "fist": recording_fist("user-17.6")}).json()["id"]
    rep = stack.load(["--calibration", cid, "--sessions", "1", "--seconds", "1"], url=f"http://{b}:8080").result(60)
    load_clean(checks, rep, f"streaming a calibration through {b}", allow_lost=False)
    checks.check(stack.on(a, "DELETE", f"/v1/calibrations/{cid}").status == 204, f"that calibration deleted through {a}")
    rep = stack.load(["--calibration", cid, "--sessions", "1", "--seconds", "1"], url=f"http://{b}:8080").result(60)
    checks.check(rep.get("no_report") and rep["exit"] != 0 and "404" in rep["stderr"],
            f"{b} refuses to stream it from then on: 404", rep["stderr"].strip()[-300:])
    # A stream ticket issued by one replica opens a stream on another.
    cid = stack.on(a, "POST", "/v1/calibrations", {"user": "ticket", "fist": recording_fist("user-17.6")}).json()["id"]
    t = stack.on(a, "POST", f"/v1/calibrations/{cid}/stream-tickets")
    checks.check(t.status in (200, 201), f"stream ticket issued by {a}", repr(t))
    upgrade = stack.on(b, "GET", f"/v1/calibrations/{cid}/stream?ticket={t.json()['ticket']}", auth=False, timeout=2,
                       headers=["Connection: Upgrade", "Upgrade: websocket", "Sec-WebSocket-Version: 13",
                                "Sec-WebSocket-Key: " + "dGhlIHNhbXBsZSBub25jZQ=="])
    checks.check(upgrade.status == 101, f"{b} opens a stream with it: 101", repr(upgrade))


def test_revoke(stack, checks):
    whole(stack)
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    reps = stack.replicas()
    a, b, _ = reps
    made = stack.on(a, "POST", "/v1/clients", {"name": f"revoke-{secrets.token_hex(6)}"})
    checks.check(made.status == 201, f"a client made through {a}", repr(made))
    client_id, token = made.json()["client"]["id"], made.json()["token"]
    auth = [f"Authorization: Bearer {token['token']}"]
    try:
        cal = stack.on(b, "POST", "/v1/calibrations", {"user": "revoked", "fist": recording_fist("user-17.6")},
                       auth=False, headers=auth)
        checks.check(cal.status == 201, f"its calibration made through {b}", repr(cal))
        cid = cal.json()["id"]
        for r in reps:
            got = stack.on(r, "GET", f"/v1/calibrations/{cid}", auth=False, headers=auth)
            checks.check(got.status == 200, f"its token works on {r}", repr(got))
        with connect(f"ws://127.0.0.1:{stack.port}/v1/calibrations/{cid}/stream",
                     additional_headers={"Authorization": f"Bearer {token['token']}"},
                     open_timeout=10, ping_interval=None, close_timeout=5) as ws:
            ws.send(json.dumps({"seq": 1, "s": recording_fist("user-17.6")[0]}))
            checks.check("angles" in json.loads(ws.recv(timeout=10)), "a stream on it through the balancer answers")
            held = {r: stack.sessions_open(r) for r in reps}
            holder = max(held, key=held.get)
            revoker = next(r for r in reps if r != holder)
            # The stream is read beside the revocation, so its close is timed as it comes.
            closed = {}

            def read_until_closed():
                try:
                    while True:
                        ws.recv(timeout=10)
                except ConnectionClosed as e:
                    closed["code"] = e.rcvd.code if e.rcvd else None
                except TimeoutError:
                    closed["code"] = "no close within 10 s"
                closed["at"] = time.monotonic()

            reader = threading.Thread(target=read_until_closed, daemon=True)
            reader.start()
            t0 = time.monotonic()
            gone = stack.on(revoker, "DELETE", f"/v1/clients/{client_id}/tokens/{token['id']}")
            answered = time.monotonic()
            checks.check(gone.status == 204, f"the token revoked through {revoker} (the stream is on {holder})", repr(gone))
            # Every request looks the token up: each replica's first request after is refused.
            for r in reps:
                refused = stack.on(r, "GET", f"/v1/calibrations/{cid}", auth=False, headers=auth)
                checks.check(refused.status == 403,
                             f"{r} refuses it on the first request after the revocation: 403", repr(refused))
            reader.join(timeout=15)
        # Timed from the revocation's answer (its commit came before), and bounded above
        # by the time from sending it.
        after = max(0.0, closed.get("at", float("inf")) - answered)
        checks.check(closed.get("code") == 4001 and after <= 2.0,
                     f"its stream on {holder} closed with {closed.get('code')} {after:.2f} s after the revocation "
                     f"was answered ({closed.get('at', float('inf')) - t0:.2f} s after it was sent)")
        checks.figure("revoke", f"revocation through {revoker}: refused by all three on their next request; "
                                f"the stream on {holder} closed {after:.2f} s after the revocation was answered")
    finally:
        stack.on(a, "DELETE", f"/v1/clients/{client_id}")
        # Without a live stored token the replicas are open again (the other cases
        # stream without one).
        wait_for(lambda: all(stack.on(r, "GET", "/v1/calibrations?limit=1", auth=False).status == 200 for r in reps),
                 10, "the replicas open again once the client is deleted", poll=0.5)


def hold_sessions(stack, n, seconds, extra=()):
    """`handfit load --reconnect` of n sessions through the balancer, once all are open:
    the load and how many sessions each replica holds."""
    load = stack.load(["--sessions", n, "--rate", 75, "--seconds", seconds, "--reconnect", *extra])
    counts = {}

    def all_open():
        counts.clear()
        counts.update({c: stack.sessions_open(c) for c in stack.replicas() if stack.running(c)})
        return sum(counts.values()) == n

    try:
        wait_for(all_open, 40, f"{n} sessions open on the replicas", poll=0.5)
    except CaseFailed:
        load.stop()
        raise
    return load, dict(counts)


def test_kill(stack, checks):
    whole(stack)
    n = 30
    load, counts = hold_sessions(stack, n, 14)
    victim = max(counts, key=counts.get)
    checks.ok(f"{n} sessions through the balancer: {counts}")
    inside = Writer(stack, container=victim)
    through = Writer(stack)
    keyed = KeyedWriter(stack)
    keyed_inside = KeyedWriter(stack, container=victim)
    for w in (inside, through, keyed, keyed_inside):
        w.start()
    time.sleep(2)
    checks.check(keyed_inside.held.wait(30), f"a keyed write held open on {victim} before the kill")
    kill_ms = now_ms()
    run(["docker", "kill", victim])
    checks.ok(f"docker kill {victim} (holding {counts[victim]} sessions)")
    time.sleep(3)
    for w in (inside, through, keyed, keyed_inside):
        w.stop()
    rep = load.result(60)
    load_clean(checks, rep, "under the kill")
    drops = rep["interruptions"]
    checks.check(len(drops) == counts[victim], f"the {counts[victim]} sessions of {victim} dropped, no other",
            f"{len(drops)} drops")
    reopened = [d["at_unix_ms"] + d["reopen_ms"] - kill_ms for d in drops if d["reopen_ms"] is not None]
    checks.check(len(reopened) == len(drops), "every one of them reopened")
    checks.check(all(d["gap_ms"] is not None for d in drops), "and each went on streaming (answers came after)")
    worst = max(reopened)
    checks.check(worst <= REOPEN_LIMIT_MS, f"open again through another replica within {REOPEN_LIMIT_MS / 1000:g} s of the kill",
            f"the last after {worst:.0f} ms")
    checks.figure("kill", f"kill of a replica holding {counts[victim]} of {n} sessions: sessions open again "
             f"{min(reopened):.0f} to {worst:.0f} ms after the kill; " + describe_drops(rep))
    checks.check(len(inside.acked) > 0, f"{len(inside.acked)} writes acknowledged by {victim} before it died "
            f"({len(inside.refused)} cut short)")
    checks.check(len(through.acked) > 0, f"{len(through.acked)} writes acknowledged through the balancer meanwhile "
            f"({len(through.refused)} not: {sorted(set(through.refused))})")
    whole(stack)
    missing = [i for i in inside.acked + through.acked if stack.balancer("GET", f"/v1/calibrations/{i}").status != 200]
    checks.check(not missing, f"all {len(inside.acked) + len(through.acked)} acknowledged writes are there", f"missing {missing[:5]}")
    checks.figure("kill", f"writes: {len(inside.acked)} acknowledged by the killed replica, "
             f"{len(through.acked)} through the balancer, none lost")
    keyed.check(checks, "kill")
    keyed_inside.check(checks, "kill")


class Http(threading.Thread):
    """Reads and writes through the balancer until stopped; every outcome counted."""

    def __init__(self, stack, cid):
        super().__init__(daemon=True)
        self.stack, self.cid = stack, cid
        self.ok, self.bad = 0, []
        self.done = threading.Event()

    def run(self):
        body = {"user": "rolling", "fist": recording_fist("user-19.1")}
        while not self.done.is_set():
            for method, path, want in (("GET", f"/v1/calibrations/{self.cid}", 200),
                                       ("POST", "/v1/calibrations", 201), ("GET", "/readyz", 200)):
                try:
                    resp = self.stack.balancer(method, path, body if method == "POST" else None, timeout=10)
                    if resp.status == want:
                        self.ok += 1
                    else:
                        self.bad.append(f"{method} {path}: {resp.status} {resp.body[:120]}")
                except (OSError, urllib.error.URLError) as e:
                    self.bad.append(f"{method} {path}: {e}")
            time.sleep(0.05)


def test_rolling(stack, checks):
    whole(stack)
    n = 30
    load, counts = hold_sessions(stack, n, 30)
    checks.ok(f"{n} sessions through the balancer: {counts}")
    cid = stack.balancer("POST", "/v1/calibrations", {"user": "rolling", "fist": recording_fist("user-17.6")}).json()["id"]
    http = Http(stack, cid)
    http.start()
    t0 = time.monotonic()
    try:
        for c in stack.replicas():
            s = time.monotonic()
            run(["docker", "restart", "-t", "10", c], timeout=40)
            restarted = time.monotonic() - s
            wait_for(lambda: stack.ready(c) and stack.in_balancer(c), 30, f"{c} back in the balancer")
            checks.ok(f"{c} restarted in {restarted:.1f} s, back in the balancer {time.monotonic() - s:.1f} s after the stop began")
    finally:
        http.done.set()
        http.join(timeout=20)
    roll = time.monotonic() - t0
    rep = load.result(60)
    checks.check(roll < 28, f"the rolling restart took {roll:.1f} s, within the load's 30 s")
    load_clean(checks, rep, "under the rolling restart")
    drops = rep["interruptions"]
    checks.check(len(drops) >= n * 2 // 3 and all(d["reopen_ms"] is not None and d["gap_ms"] is not None for d in drops),
            f"{len(drops)} session drops, each reopened and streaming again", describe_drops(rep))
    checks.check(not http.bad, f"{http.ok} HTTP requests through the balancer meanwhile, none failed",
            f"{len(http.bad)} failed: {http.bad[:5]}")
    checks.figure("rolling", f"rolling restart of 3 replicas in {roll:.1f} s under {n} sessions: " + describe_drops(rep)
             + f"; {http.ok} HTTP requests, 0 failed")


@needs_postgres
def test_pg_cut(stack, checks):
    whole(stack)
    n = 30
    load, counts = hold_sessions(stack, n, 30)
    victim = max(counts, key=counts.get)
    checks.ok(f"{n} sessions through the balancer: {counts}")
    before = stack.on(victim, "POST", "/v1/calibrations", {"user": "before-cut", "fist": recording_fist("user-17.6")})
    checks.check(before.status == 201, f"a write through {victim} before the cut", repr(before))
    stot_ip = stack.front_ip(victim)
    t0 = time.monotonic()
    run(["docker", "network", "disconnect", stack.back, victim])
    checks.ok(f"PostgreSQL cut off from {victim} (docker network disconnect {stack.back})")
    wait_for(lambda: not stack.ready(victim), 5, f"{victim}'s /readyz failing", poll=0.1)
    unready = time.monotonic() - t0
    checks.check(unready <= 5, f"{victim}'s /readyz fails {unready:.1f} s after the cut")
    wait_for(lambda: stack.slots().get(stot_ip, ("", 0))[0].startswith("DOWN"), 10, f"the balancer taking {victim} out", poll=0.1)
    out = time.monotonic() - t0
    checks.ok(f"the balancer took it out {out:.1f} s after the cut")
    stot = stack.slots().get(stot_ip, ("", -1))[1]
    probe = stack.load(["--sessions", 6, "--seconds", 2]).result(60)
    load_clean(checks, probe, "6 new sessions through the balancer", allow_lost=False)
    checks.check(stack.slots().get(stot_ip, ("", -2))[1] == stot, f"none of them went to {victim}")
    writes = []
    for path, body in (("/v1/calibrations", {"user": "during-cut", "fist": recording_fist("user-17.6")}),
                       ("/v1/base-persons", {"profile": bundled_profile_as("replicas-cut", 25.0)})):
        w = stack.on(victim, "POST", path, body, timeout=30)
        writes.append(w)
        checks.check(w.status == 503 and "application/problem+json" in w.ctype and w.seconds < WRITE_LIMIT_S,
                f"POST {path} on {victim}: 503 problem+json in {w.seconds:.1f} s", repr(w))
    live = stack.sessions_open(victim)
    checks.check(live == counts[victim], f"its {live} live sessions are still open")
    time.sleep(2)
    run(["docker", "network", "connect", stack.back, victim])
    t1 = time.monotonic()
    back = wait_for(lambda: stack.ready(victim), 20, f"{victim} ready again")
    wait_for(lambda: stack.in_balancer(victim), 10, "the balancer taking it back")
    again = time.monotonic() - t1
    checks.ok(f"connected again: ready after {back:.1f} s, in the balancer after {again:.1f} s")
    after = stack.on(victim, "POST", "/v1/calibrations", {"user": "after-cut", "fist": recording_fist("user-17.6")})
    checks.check(after.status == 201, f"a write through {victim} after", repr(after))
    got = stack.on(victim, "GET", f"/v1/calibrations/{before.json()['id']}")
    checks.check(got.status == 200 and got.json() == before.json(), "the write from before the cut is there, whole")
    rep = load.result(60)
    load_clean(checks, rep, "through the cut", allow_lost=False)
    checks.check(not rep["interruptions"], f"no session dropped ({counts[victim]} streamed on {victim} all along)",
            describe_drops(rep))
    checks.figure("pg-cut", f"PostgreSQL cut off from a replica holding {counts[victim]} of {n} sessions: /readyz failed "
             f"after {unready:.1f} s, out of the balancer after {out:.1f} s, writes 503 in "
             f"{max(w.seconds for w in writes):.1f} s at most, no session dropped; reconnected: ready after "
             f"{back:.1f} s, back in the balancer after {again:.1f} s")


@needs_postgres
def test_pg_kill(stack, checks):
    whole(stack)
    n = 30
    reps = stack.replicas()
    started = {c: stack.inspect(c, "{{.State.StartedAt}} {{.RestartCount}}") for c in reps}
    load, counts = hold_sessions(stack, n, 30)
    checks.ok(f"{n} sessions through the balancer: {counts}")
    before = stack.balancer("POST", "/v1/calibrations", {"user": "before-kill", "fist": recording_fist("user-17.6")})
    checks.check(before.status == 201, "a write through the balancer before", repr(before))
    keyed = KeyedWriter(stack)
    keyed.start()
    time.sleep(1)
    pg = stack.postgres()
    t0 = time.monotonic()
    run(["docker", "kill", pg])
    checks.ok(f"docker kill {pg}")
    wait_for(lambda: not any(stack.ready(c) for c in reps), 10, "every replica unready", poll=0.2)
    unready = time.monotonic() - t0
    checks.ok(f"every replica's /readyz fails {unready:.1f} s after the kill")
    w = stack.on(reps[0], "POST", "/v1/calibrations", {"user": "during-kill", "fist": recording_fist("user-17.6")}, timeout=30)
    checks.check(w.status == 503 and "application/problem+json" in w.ctype and w.seconds < WRITE_LIMIT_S,
            f"a write on a replica meanwhile: 503 problem+json in {w.seconds:.1f} s", repr(w))
    # With no replica ready the balancer answers for them, in the same form.
    wait_for(lambda: stack.in_service() == 0, 10, "the balancer taking every replica out")
    health = stack.balancer("GET", "/balancer/healthz", auth=False)
    checks.check(health.status == 503, "/balancer/healthz: 503", repr(health))
    lb = stack.balancer("POST", "/v1/calibrations", {"user": "during-kill", "fist": recording_fist("user-17.6")})
    checks.check(lb.status == 503 and "application/problem+json" in lb.ctype and lb.json()["code"] == "unavailable",
            "a write through the balancer: 503 problem+json `unavailable` from the balancer", repr(lb))
    run(["docker", "start", pg])
    t1 = time.monotonic()
    wait_for(lambda: stack.inspect(pg, "{{.State.Health.Status}}") == "healthy", 60, "PostgreSQL healthy again")
    healthy = time.monotonic() - t1
    wait_for(lambda: all(stack.ready(c) for c in reps), 30, "every replica ready again")
    ready = time.monotonic() - t1
    wait_for(lambda: stack.up_count() == 3, 15, "three replicas up in the balancer")
    up = time.monotonic() - t1
    checks.ok(f"PostgreSQL started again: healthy after {healthy:.1f} s, every replica ready after {ready:.1f} s, "
         f"all in the balancer after {up:.1f} s")
    now = {c: stack.inspect(c, "{{.State.StartedAt}} {{.RestartCount}}") for c in reps}
    checks.check(now == started, "no replica was restarted", f"{started} then {now}")
    time.sleep(1)
    keyed.stop()
    keyed.check(checks, "pg-kill")
    for c in reps:
        w = stack.on(c, "POST", "/v1/calibrations", {"user": "after-kill", "fist": recording_fist("user-17.6")})
        checks.check(w.status == 201, f"a write through {c} after", repr(w))
    got = stack.balancer("GET", f"/v1/calibrations/{before.json()['id']}")
    checks.check(got.status == 200 and got.json() == before.json(), "the write from before the kill is there, whole")
    rep = load.result(60)
    load_clean(checks, rep, "through the kill of PostgreSQL", allow_lost=False)
    checks.check(not rep["interruptions"], "no session dropped", describe_drops(rep))
    checks.figure("pg-kill", f"PostgreSQL killed: every replica unready after {unready:.1f} s, writes 503 in "
             f"{w.seconds:.1f} s; started again: replicas ready {ready - healthy:.1f} s after PostgreSQL was "
             f"healthy ({healthy:.1f} s), none restarted, no session dropped")


def test_load(stack, checks):
    whole(stack)
    sessions = int(os.environ.get("HANDFIT_LOAD_SESSIONS", "200"))
    seconds = float(os.environ.get("HANDFIT_LOAD_SECONDS", "15"))
    args = ["--sessions", sessions, "--rate", 75, "--seconds", seconds]
    one = stack.replicas()[0]
    runs = [("through the balancer to 3 replicas", "http://balancer:8080"),
            (f"directly to one replica ({one})", f"http://{one}:8080")]
    results = []
    for what, url in runs:
        rep = stack.load(args, url=url).result(seconds + 90)
        load_clean(checks, rep, what, allow_lost=False)
        results.append((what, rep))
    # The other two stopped (not removed: `down -v` then removes their volumes too).
    for c in stack.replicas()[1:]:
        run(["docker", "stop", "-t", "10", c], timeout=40)
    wait_for(lambda: stack.up_count() == 1 and stack.in_balancer(one), 40, "one replica up in the balancer")
    rep = stack.load(args, url="http://balancer:8080").result(seconds + 90)
    what = "through the balancer to that one replica"
    load_clean(checks, rep, what, allow_lost=False)
    results.append((what, rep))
    for what, rep in results:
        checks.figure("load", f"{what}: " + describe_load(rep))
    direct, single = results[1][1], results[2][1]
    ratio = lambda a, b: "-" if not a or not b else f"{a / b:.2f}"
    checks.figure("load", f"balancer overhead on one replica: p50 x{ratio(single['latency_ms'][0], direct['latency_ms'][0])}, "
             f"p99 x{ratio(single['latency_ms'][1], direct['latency_ms'][1])} "
             f"(+{single['latency_ms'][0] - direct['latency_ms'][0]:.2f} ms at p50)")
