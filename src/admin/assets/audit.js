// Audit: the server's log of admin actions and calibration changes, newest first,
// filtered by action, principal or object, a page at a time (older pages by `before`).

import { api } from './api.js';
import { errorWords, field, fill, h, messageArea, say, sortableTable, when } from './ui.js';

export const title = 'Audit log';

/** Entries a page. */
const PAGE_SIZE = 50;

/** The actions the server records (src/service/audit.rs), offered while typing. */
const ACTIONS = [
  'calibration.create',
  'calibration.delete',
  'calibration.enroll',
  'user.erase',
  'base_person.create',
  'base_person.replace',
  'base_person.rename',
  'base_person.delete',
  'client.create',
  'client.delete',
  'token.create',
  'token.revoke',
];

function who(e) {
  if (!e.principal) return h('span', { class: 'muted' }, 'anonymous (no client tokens yet)');
  return h('span', { title: e.principal }, e.principal_name ?? e.principal);
}

function outcome(e) {
  return h('span', { class: `badge ${e.outcome === 'ok' ? 'ok' : 'bad'}` }, e.outcome);
}

export function mount(root) {
  const msg = messageArea();
  const range = h('p', { class: 'muted', id: 'audit-range' });
  const table = sortableTable({
    caption: 'Entries, newest first',
    sortKey: 'seq',
    descending: true,
    empty: 'No entries.',
    rowProps: (e) => ({ dataset: { seq: e.seq, action: e.action, object: e.object ?? '', outcome: e.outcome } }),
    columns: [
      { key: 'seq', label: '#', numeric: true, value: (e) => e.seq },
      { key: 'at', label: 'Time', nowrap: true, value: (e) => e.at, cell: (e) => h('time', { datetime: e.at }, when(e.at)) },
      { key: 'who', label: 'Who', value: (e) => e.principal_name ?? e.principal ?? '', cell: who },
      { key: 'action', label: 'Action', value: (e) => e.action, cell: (e) => h('code', {}, e.action) },
      { key: 'object', label: 'Object', value: (e) => e.object ?? '', cell: (e) => (e.object ? h('code', {}, e.object) : '—') },
      { key: 'address', label: 'Address', value: (e) => e.address ?? '', cell: (e) => e.address ?? '—' },
      { key: 'outcome', label: 'Outcome', value: (e) => e.outcome, cell: outcome },
      { key: 'detail', label: 'Detail', cell: (e) => (e.detail ? h('code', { class: 'detail' }, JSON.stringify(e.detail)) : '') },
    ],
  });

  const principals = h('datalist', { id: 'audit-principals' });
  const actions = h('datalist', { id: 'audit-actions' }, ACTIONS.map((a) => h('option', { value: a })));
  const filter = h(
    'form',
    { class: 'row filter', role: 'search', 'aria-label': 'Filter the audit log' },
    field('Action', { name: 'action', autocomplete: 'off', spellcheck: 'false', placeholder: 'all actions', list: 'audit-actions' }),
    field('Principal (id)', { name: 'principal', autocomplete: 'off', spellcheck: 'false', placeholder: 'everyone', list: 'audit-principals' }),
    field('Object (id)', { name: 'object', autocomplete: 'off', spellcheck: 'false', placeholder: 'all objects' }),
    h('button', { type: 'submit', class: 'secondary' }, 'Filter'),
    actions,
    principals,
  );

  const newest = h('button', { type: 'button', class: 'secondary', id: 'audit-newest', disabled: true }, 'Newest');
  const newer = h('button', { type: 'button', class: 'secondary', id: 'audit-newer', disabled: true }, 'Newer');
  const older = h('button', { type: 'button', class: 'secondary', id: 'audit-older', disabled: true }, 'Older');
  const paging = h('div', { class: 'actions paging' }, newest, newer, older);

  // The `before` of each page shown so far: [undefined] is the newest page.
  let pages = [undefined];
  let last;
  let stopped = false;

  async function load() {
    const before = pages[pages.length - 1];
    const q = new URLSearchParams({ limit: String(PAGE_SIZE) });
    for (const key of ['action', 'principal', 'object']) {
      const v = filter.elements[key].value.trim();
      if (v) q.set(key, v);
    }
    if (before !== undefined) q.set('before', String(before));
    try {
      const { entries } = await api('GET', `/v1/audit?${q}`);
      if (stopped) return;
      table.setRows(entries);
      last = entries.length ? entries[entries.length - 1].seq : undefined;
      older.disabled = entries.length < PAGE_SIZE;
      newer.disabled = pages.length < 2;
      newest.disabled = pages.length < 2;
      fill(
        range,
        entries.length
          ? `Page ${pages.length}: ${entries.length} entr${entries.length === 1 ? 'y' : 'ies'}, #${entries[0].seq} to #${last}.`
          : `Page ${pages.length}: no entries.`,
      );
      say(msg, 'info', '');
    } catch (err) {
      if (stopped) return;
      say(msg, 'error', `Could not load the audit log: ${errorWords(err)}`);
    }
  }

  filter.addEventListener('submit', (e) => {
    e.preventDefault();
    pages = [undefined];
    load();
  });
  older.addEventListener('click', () => {
    if (last === undefined) return;
    pages.push(last);
    load();
  });
  newer.addEventListener('click', () => {
    if (pages.length > 1) pages.pop();
    load();
  });
  newest.addEventListener('click', () => {
    pages = [undefined];
    load();
  });

  async function loadPrincipals() {
    try {
      const { clients } = await api('GET', '/v1/clients');
      if (stopped) return;
      fill(principals, clients.map((c) => h('option', { value: c.id, label: `${c.name}${c.deleted_at ? ' (deleted)' : ''}` })));
    } catch {
      // Only the suggestions are missing; the log itself says what failed.
    }
  }

  root.append(h('h1', {}, title), filter, msg, range, h('div', { class: 'scroll' }, table.el), paging);
  load();
  loadPrincipals();
  return () => {
    stopped = true;
  };
}
