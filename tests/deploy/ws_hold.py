#!/usr/bin/env python3
"""Holds one handfit streaming session open until the server closes it.

Streams FRAMES frames (taken from a recording's first motion) to a calibration, checks
that every frame is answered with its own seq and 5x3 angles, prints `streaming
FRAMES` on standard output, then waits (at most --wait seconds) for the server to close
the WebSocket and prints `closed CODE`. Exits 0 when the close code is --expect-code,
1 otherwise (and on any protocol surprise), with the reason on standard error.

Usage: ws_hold.py WS_URL RECORDING_JSON [--frames N] [--wait S] [--expect-code C]
Needs the `websockets` package (13 or newer).
"""

import argparse
import json
import sys

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect


def fail(message: str) -> None:
    print(f"ws_hold: {message}", file=sys.stderr)
    sys.exit(1)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("url")
    parser.add_argument("recording")
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--wait", type=float, default=60.0)
    parser.add_argument("--expect-code", type=int, default=1001)
    args = parser.parse_args()

    with open(args.recording, encoding="utf-8") as f:
        motions = json.load(f)["motions"]
    trials = motions[sorted(motions)[0]]
    frames = [frame["s"] for trial in trials for frame in trial][: args.frames]
    if len(frames) < args.frames:
        fail(f"the recording has only {len(frames)} frames, {args.frames} wanted")

    # No keepalive pings from this side: the session must stay open on the server's terms.
    with connect(args.url, open_timeout=10, ping_interval=None, close_timeout=5) as ws:
        for seq, s in enumerate(frames, start=1):
            ws.send(json.dumps({"seq": seq, "s": s}))
            answer = json.loads(ws.recv(timeout=10))
            if answer.get("seq") != seq or "angles" not in answer:
                fail(f"frame {seq} was answered with {answer}")
            angles = answer["angles"]
            if len(angles) != 5 or any(len(row) != 3 for row in angles):
                fail(f"frame {seq}: angles are not 5 rows of 3: {angles}")
        print(f"streaming {len(frames)}", flush=True)
        try:
            message = ws.recv(timeout=args.wait)
            fail(f"expected the server to close, got a message: {message!r}")
        except TimeoutError:
            fail(f"the server did not close the session within {args.wait} s")
        except ConnectionClosed as closed:
            code = closed.rcvd.code if closed.rcvd is not None else None
            print(f"closed {code}", flush=True)
            if code != args.expect_code:
                fail(f"close code {code}, expected {args.expect_code} ({closed})")


if __name__ == "__main__":
    main()
