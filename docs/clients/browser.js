// A browser client of handfit, as an ES module with no dependencies:
//
//   import { calibrate, streamFrames } from './browser.js';
//   const cal = await calibrate('https://handfit.example.com', { user: 'alice', fist });
//   const answers = await streamFrames({ baseUrl: 'https://handfit.example.com',
//     calibrationId: cal.id, frames, onAnswer: (a) => draw(a.angles) });
//
// The page's origin must be in the server's --allowed-origins (CORS for REST, the
// Origin check for the WebSocket). A token, when the server wants one, goes in the
// Authorization header of REST calls only: the socket is opened with a single-use
// ticket asked for with that header, never with the token in its URL.

/**
 * Calls the REST API; a refusal throws an Error with the server's problem detail. A
 * write given a `key` is sent with it as its Idempotency-Key and retried with the same
 * key when the answer says to (503, 408, 429) or never comes (a dropped connection):
 * the server answers a retry of a write it made with the first answer, so it is made
 * once.
 */
async function rest(baseUrl, method, path, { token, body, key } = {}) {
  const headers = { Accept: 'application/json' };
  if (token) headers.Authorization = `Bearer ${token}`;
  if (body !== undefined) headers['Content-Type'] = 'application/json';
  if (key) headers['Idempotency-Key'] = key;
  const attempts = key ? 6 : 1;
  for (let attempt = 1; ; attempt++) {
    let res;
    try {
      res = await fetch(baseUrl + path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
    } catch (e) {
      if (attempt >= attempts) throw e;
      await new Promise((r) => setTimeout(r, 250 * 2 ** attempt));
      continue;
    }
    if ([503, 408, 429].includes(res.status) && attempt < attempts) {
      const after = Number(res.headers.get('Retry-After'));
      await new Promise((r) => setTimeout(r, Math.min(5000, after > 0 ? after * 1000 : 250 * 2 ** attempt)));
      continue;
    }
    const answer = res.status === 204 ? null : await res.json();
    if (!res.ok) throw new Error(`${method} ${path}: ${res.status} ${answer?.code}: ${answer?.detail}`);
    return answer;
  }
}

/** A new random Idempotency-Key (getRandomValues works outside secure contexts too). */
function newKey() {
  const bytes = crypto.getRandomValues(new Uint8Array(16));
  return Array.from(bytes, (b) => b.toString(16).padStart(2, '0')).join('');
}

/** Calibrates a user from one clenched fist (frames of 5 values, thumb first). */
export function calibrate(baseUrl, { user, fist, normalization, mode, token }) {
  return rest(baseUrl, 'POST', '/v1/calibrations', {
    token, body: { user, fist, normalization, mode }, key: newKey(),
  });
}

/** The WebSocket URL of a calibration's stream, with a ticket when a token is given. */
async function streamUrl(baseUrl, calibrationId, token) {
  const id = encodeURIComponent(calibrationId);
  const url = new URL(`/v1/calibrations/${id}/stream`, baseUrl);
  url.protocol = url.protocol === 'https:' ? 'wss:' : 'ws:';
  if (token) {
    const { ticket } = await rest(baseUrl, 'POST', `/v1/calibrations/${id}/stream-tickets`, { token });
    url.searchParams.set('ticket', ticket);
  }
  return url.href;
}

/**
 * Streams frames at rateHz and resolves with one answer per frame, in order. At most
 * maxInFlight frames wait for their answer (the server answers each in turn); a
 * connection that drops is replaced by a new session that goes on from the first
 * unanswered frame (seq numbers are the index of the frame, the client's own).
 */
export function streamFrames({ baseUrl, calibrationId, frames, rateHz = 75, token, onAnswer = () => {}, maxInFlight = 32, maxReconnects = 5 }) {
  const answers = new Array(frames.length);
  let answered = 0;
  let reconnects = 0;

  return new Promise((resolve, reject) => {
    async function open() {
      let ws;
      try {
        ws = new WebSocket(await streamUrl(baseUrl, calibrationId, token));
      } catch (e) {
        return reject(e);
      }
      let next = answered; // resend what the last session did not answer
      let timer;
      const t0 = performance.now();
      const first = next;

      function pump() {
        // Frames due by now at the rate, but never more than maxInFlight unanswered.
        const due = first + Math.floor(((performance.now() - t0) / 1000) * rateHz) + 1;
        while (next < frames.length && next < due && next - answered < maxInFlight) {
          ws.send(JSON.stringify({ seq: next, s: frames[next] }));
          next += 1;
        }
        if (next < frames.length) timer = setTimeout(pump, 1000 / rateHz);
      }

      ws.onopen = pump;
      ws.onmessage = (ev) => {
        const msg = JSON.parse(ev.data);
        answers[answered] = msg; // answers come in the order the frames were sent
        answered += 1;
        onAnswer(msg);
        if (answered === frames.length) {
          clearTimeout(timer);
          ws.close(1000, 'done');
          resolve(answers);
        }
      };
      ws.onclose = (ev) => {
        clearTimeout(timer);
        if (answered === frames.length) return;
        // 1001: the server is going away; 1006: the connection dropped (or the upgrade
        // was refused: the page's origin not allowed, a bad ticket); 1008: stalled.
        if ([1001, 1006, 1008].includes(ev.code) && reconnects < maxReconnects) {
          reconnects += 1;
          setTimeout(open, Math.min(5000, 250 * 2 ** reconnects));
        } else {
          reject(new Error(`the stream closed with ${ev.code} ${ev.reason} after ${answered} of ${frames.length} answers`));
        }
      };
    }
    open();
  });
}
