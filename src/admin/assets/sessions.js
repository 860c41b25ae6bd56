// Streaming sessions: the live ones and the recently finished, with the client that
// opened each, refreshed every few seconds while the page is shown.

import { api } from './api.js';
import { errorWords, fill, h, messageArea, say, sortableTable, when } from './ui.js';

export const title = 'Sessions';

const REFRESH_MS = 3000;

/** What each close code means (the table of the streaming route in openapi.yaml). */
const CLOSE_CODES = {
  1000: 'closed by the client',
  1001: 'server shutting down',
  1002: 'protocol error',
  1005: 'client closed without a code',
  1006: 'dropped without a close frame',
  1007: 'text not UTF-8',
  1008: 'policy: silent, or not reading its answers',
  1009: 'message too large',
};

function calLink(id) {
  return h('a', { href: `#/calibrations/${encodeURIComponent(id)}` }, h('code', {}, id.slice(0, 8)));
}

export function mount(root) {
  const msg = messageArea();
  // Principal id → name, read once after the first answer (so that a refused token is
  // refused once): the sessions refresh, the clients rarely change.
  let names;
  const clientOf = (s) => (s.client ? (names?.get(s.client) ?? s.client) : '—');
  const clientColumn = { key: 'client', label: 'Client', value: clientOf };
  const updated = h('p', { class: 'muted', 'aria-live': 'off' });
  const live = sortableTable({
    caption: 'Live sessions',
    sortKey: 'started',
    descending: true,
    empty: 'No live session.',
    columns: [
      { key: 'id', label: 'Session', value: (s) => s.id, cell: (s) => h('code', {}, s.id.slice(0, 8)) },
      { key: 'cal', label: 'Calibration', value: (s) => s.calibration_id, cell: (s) => calLink(s.calibration_id) },
      clientColumn,
      { key: 'started', label: 'Started', value: (s) => s.started_at, cell: (s) => when(s.started_at) },
      { key: 'frames', label: 'Frames', numeric: true, value: (s) => s.frames },
      { key: 'errors', label: 'Errors', numeric: true, value: (s) => s.errors },
    ],
  });
  const recent = sortableTable({
    caption: 'Recently finished',
    sortKey: 'ended',
    descending: true,
    empty: 'No finished session yet.',
    columns: [
      { key: 'id', label: 'Session', value: (s) => s.id, cell: (s) => h('code', {}, s.id.slice(0, 8)) },
      { key: 'cal', label: 'Calibration', value: (s) => s.calibration_id, cell: (s) => calLink(s.calibration_id) },
      clientColumn,
      { key: 'started', label: 'Started', value: (s) => s.started_at, cell: (s) => when(s.started_at) },
      { key: 'ended', label: 'Ended', value: (s) => s.ended_at, cell: (s) => when(s.ended_at) },
      { key: 'frames', label: 'Frames', numeric: true, value: (s) => s.frames },
      { key: 'errors', label: 'Errors', numeric: true, value: (s) => s.errors },
      {
        key: 'close',
        label: 'Close code',
        value: (s) => s.close_code ?? 0,
        cell: (s) => (s.close_code ? `${s.close_code} ${CLOSE_CODES[s.close_code] ?? ''}` : '—'),
      },
    ],
  });
  root.append(
    h('h1', {}, title),
    updated,
    msg,
    h('div', { class: 'scroll' }, live.el),
    h('div', { class: 'scroll' }, recent.el),
  );

  let timer;
  let stopped = false;
  async function refresh() {
    try {
      const s = await api('GET', '/v1/sessions?limit=50');
      if (stopped) return;
      if (!names) {
        names = await api('GET', '/v1/clients').then(
          ({ clients }) => new Map(clients.map((c) => [c.id, c.name])),
          () => new Map(), // without names the ids are shown
        );
        if (stopped) return;
      }
      live.setRows(s.live);
      recent.setRows(s.recent);
      fill(updated, `${s.live.length} live · updated ${when(new Date().toISOString())} · every ${REFRESH_MS / 1000} s`);
      say(msg, 'info', '');
    } catch (err) {
      if (stopped) return;
      say(msg, 'error', `Could not load the sessions: ${errorWords(err)}`);
    }
    timer = setTimeout(refresh, REFRESH_MS);
  }
  refresh();
  return () => {
    stopped = true;
    clearTimeout(timer);
  };
}
