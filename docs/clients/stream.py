"""Streams glove frames to a handfit server and reads back joint angles.

    pip install websockets
    python3 stream.py http://127.0.0.1:8080 CALIBRATION_ID frames.json [--rate 75]
    python3 stream.py https://gloves.example:8443 CALIBRATION_ID frames.json --cafile ca.pem

frames.json is a recording (`{"motions": {name: [trial, ...]}}`, each frame `{"s",
"angles"}`, as in profiles/*.recording.json) or a plain list of 5-value frames. The
values must be of the kind the calibration takes (raw or normalized). The last line
printed is a JSON summary; with a recording, it holds the mean absolute error against
the recording's true angles.

What it shows:
- one sender at a fixed rate, one reader; the server answers every frame, in order;
- at most --in-flight frames unanswered: the sender waits for the reader (back-pressure);
- seq numbers are the client's own: here, the frame's index in the file;
- a dropped connection is followed by a new session on the same calibration, going on
  from the first frame not yet answered;
- pings are answered by the websockets library itself;
- an https:// server is streamed to over wss://, trusting the system's CAs, or with
  --cafile the CA (or self-signed certificate) of a PEM file.
"""

import argparse
import asyncio
import json
import ssl
import sys
import time

import websockets
from websockets.exceptions import ConnectionClosed, InvalidStatus

# Close codes after which a new session is worth opening: the server going away (1001,
# another replica may take over), a dropped connection (1006), and the policy close
# (1008) a stalled client gets.
RECONNECT_CODES = {1001, 1006, 1008}


def load_frames(path):
    data = json.load(open(path))
    if isinstance(data, list):
        return [(s, None) for s in data]
    return [(f["s"], f["angles"]) for trials in data["motions"].values() for trial in trials for f in trial]


def stream_url(base, calibration_id):
    scheme = "wss" if base.startswith("https") else "ws"
    return f"{scheme}{base[base.index(':'):].rstrip('/')}/v1/calibrations/{calibration_id}/stream"


async def session(url, headers, frames, answers, start, rate, in_flight, tls=None):
    """One WebSocket session from frame `start` on; returns when every frame is answered
    (close code 1000) or raises ConnectionClosed when the connection ends early. `tls`
    is the SSL context of a wss:// URL (None: the library's default, the system's CAs)."""
    options = {"ssl": tls} if tls is not None else {}
    async with websockets.connect(url, additional_headers=headers, max_size=2**20, **options) as ws:
        answered = asyncio.Semaphore(in_flight)

        async def send():
            period = 1.0 / rate
            t0 = time.monotonic()
            for i in range(start, len(frames)):
                await answered.acquire()  # back-pressure: wait when too many are unanswered
                await asyncio.sleep(max(0.0, t0 + (i - start) * period - time.monotonic()))
                await ws.send(json.dumps({"seq": i, "s": frames[i][0], "t": time.monotonic()}))

        sender = asyncio.create_task(send())
        try:
            for i in range(start, len(frames)):
                msg = json.loads(await ws.recv())
                answered.release()
                # One answer per frame, in the order sent: the i-th answer is frame i's.
                if msg.get("seq", i) != i:
                    raise RuntimeError(f"an answer for frame {msg.get('seq')} came where frame {i}'s was due")
                if msg.get("type") == "error":
                    print(f"frame {i} refused: {msg['detail']}", file=sys.stderr)
                else:
                    msg["latency_ms"] = (time.monotonic() - msg.pop("t")) * 1000
                answers[i] = msg
            await sender
        finally:
            sender.cancel()
        # Leaving the block closes with 1000.


async def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("url", help="the server, http://HOST:PORT (https://HOST:PORT with TLS)")
    p.add_argument("calibration", help="calibration id")
    p.add_argument("frames", help="a recording or a JSON list of 5-value frames")
    p.add_argument("--token", help="a client token, sent in the Authorization header")
    p.add_argument("--rate", type=float, default=75.0, help="frames per second (default 75)")
    p.add_argument("--in-flight", type=int, default=64, help="unanswered frames allowed (default 64)")
    p.add_argument("--limit", type=int, help="stream only the first N frames")
    p.add_argument("--answers", help="write every answer, one JSON line per frame, to this file")
    p.add_argument("--cafile", help="for an https:// server: trust the CA certificates of this PEM file")
    args = p.parse_args()
    if args.cafile and not args.url.startswith("https://"):
        p.error("--cafile is for an https:// server")
    tls = ssl.create_default_context(cafile=args.cafile) if args.cafile else None

    frames = load_frames(args.frames)[: args.limit]
    headers = {"Authorization": f"Bearer {args.token}"} if args.token else {}
    url = stream_url(args.url, args.calibration)
    answers = {}
    reconnects = 0
    while len(answers) < len(frames):
        start = next(i for i in range(len(frames)) if i not in answers)
        try:
            await session(url, headers, frames, answers, start, args.rate, args.in_flight, tls)
        except InvalidStatus as e:  # refused before the upgrade: problem+json says why
            body = e.response.body.decode(errors="replace")
            if e.response.status_code != 503 or reconnects >= 5:
                sys.exit(f"the server refused the session ({e.response.status_code}): {body}")
        except (ConnectionClosed, OSError) as e:
            code = getattr(getattr(e, "rcvd", None), "code", 1006)
            if code not in RECONNECT_CODES or reconnects >= 5:
                sys.exit(f"the session ended with close code {code}: {e}")
        else:
            continue
        reconnects += 1
        await asyncio.sleep(min(5.0, 0.25 * 2**reconnects))  # back off, then a new session

    estimates = [answers[i] for i in range(len(frames))]
    if args.answers:
        with open(args.answers, "w") as out:
            for a in estimates:
                out.write(json.dumps(a) + "\n")
    summary = {"frames": len(frames), "errors": sum(1 for a in estimates if a.get("type") == "error"), "reconnects": reconnects}
    truth = [(a, t) for a, (_, t) in zip(estimates, frames) if t is not None and "angles" in a]
    if truth:
        total = sum(abs(x - y) for a, t in truth for ra, rt in zip(a["angles"], t) for x, y in zip(ra, rt))
        summary["mean_abs_error_deg"] = total / (15 * len(truth))
    latencies = sorted(a["latency_ms"] for a in estimates if "latency_ms" in a)
    if latencies:
        summary["p50_latency_ms"] = latencies[len(latencies) // 2]
    print(json.dumps(summary))


if __name__ == "__main__":
    asyncio.run(main())
