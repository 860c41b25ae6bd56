// The panel's one way to the server: the public REST API. The admin token is kept in
// sessionStorage (gone when the tab closes) and sent only in the Authorization header,
// never in a URL. Error answers (problem+json) become ApiError with the server's words.

const TOKEN_KEY = 'handfit.admin-token';

export const token = {
  get: () => sessionStorage.getItem(TOKEN_KEY),
  set: (t) => sessionStorage.setItem(TOKEN_KEY, t),
  clear: () => sessionStorage.removeItem(TOKEN_KEY),
};

export class ApiError extends Error {
  constructor(status, code, detail) {
    super(detail);
    this.status = status;
    this.code = code;
    this.detail = detail;
  }

  /** The server's detail with its status and code, for showing as it is. */
  get words() {
    return this.status ? `${this.detail} (${this.status} ${this.code})` : this.detail;
  }
}

let refused = () => {};

/** Called with the ApiError when the server refuses the token (401 or 403). */
export function onTokenRefused(handler) {
  refused = handler;
}

/** A path with each interpolated value URL-encoded: path`/v1/x/${id}`. */
export function path(strings, ...values) {
  return strings.reduce((out, s, i) => out + s + (i < values.length ? encodeURIComponent(values[i]) : ''), '');
}

/**
 * Calls the REST API. `body` is sent as JSON (a string is sent as it is). Answers the
 * parsed JSON, or null for 204; throws ApiError otherwise. A refused token is also
 * reported to the onTokenRefused handler, unless `checking` (the sign-in's own check).
 * `headers` adds the caller's own (an `Idempotency-Key`).
 */
export async function api(method, url, body, { checking = false, headers: extra = {} } = {}) {
  const headers = { Accept: 'application/json', ...extra };
  const t = token.get();
  if (t) headers.Authorization = `Bearer ${t}`;
  let payload;
  if (body !== undefined) {
    headers['Content-Type'] = 'application/json';
    payload = typeof body === 'string' ? body : JSON.stringify(body);
  }
  let res;
  try {
    res = await fetch(url, { method, headers, body: payload, cache: 'no-store', credentials: 'omit' });
  } catch (e) {
    throw new ApiError(0, 'network', `the server could not be reached (${e.message})`);
  }
  if (res.status === 204) return null;
  const type = res.headers.get('content-type') ?? '';
  const text = await res.text();
  if (!res.ok) {
    let code = `http_${res.status}`;
    let detail = text.trim() || res.statusText;
    if (type.includes('json')) {
      try {
        const problem = JSON.parse(text);
        code = problem.code ?? code;
        detail = problem.detail ?? detail;
      } catch {
        // Not JSON after all: keep the text.
      }
    }
    const err = new ApiError(res.status, code, detail);
    if (!checking && (res.status === 401 || res.status === 403)) refused(err);
    throw err;
  }
  return type.includes('json') ? JSON.parse(text) : text;
}

/**
 * Opens a streaming session on a calibration. Browsers cannot set Authorization on a
 * WebSocket and a token must not go in a URL, so the panel first asks for a single-use
 * ticket with its token (in the header) and opens the socket with that ticket.
 */
export async function openStream(calibrationId) {
  const { ticket } = await api('POST', path`/v1/calibrations/${calibrationId}/stream-tickets`);
  const scheme = location.protocol === 'https:' ? 'wss:' : 'ws:';
  return new WebSocket(`${scheme}//${location.host}${path`/v1/calibrations/${calibrationId}/stream`}?ticket=${encodeURIComponent(ticket)}`);
}
