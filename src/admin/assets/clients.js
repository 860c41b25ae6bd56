// Clients: the principals (configured on the command line, or stored), their tokens by
// id and dates, creating a client, drawing another token, revoking one, deleting a
// client. A drawn token's text is shown once, in a box of its own; dismissing the box
// or leaving the page removes it from the page (it is never stored or put in a URL).

import { api, path } from './api.js';
import { confirmDialog, errorWords, field, fill, h, messageArea, say, sortableTable, when, whenShort } from './ui.js';

export const title = 'Clients';

/** The scopes a stored client can have, as `POST /v1/clients` takes them (default first). */
const SCOPES = [
  { name: 'client', summary: 'sees its own calibrations only' },
  { name: 'admin', summary: 'sees and manages everything' },
];

function live(tokens) {
  return tokens.filter((t) => !t.revoked_at);
}

export function mount(root) {
  const listMsg = messageArea();
  // The one place a drawn token's text is shown; emptied (not just hidden) when done.
  const tokenBox = h('section', { class: 'card token-box', id: 'token-box', hidden: true, 'aria-live': 'polite', 'aria-labelledby': 'token-box-title' });

  function dismissToken() {
    const input = tokenBox.querySelector('input');
    if (input) input.value = '';
    fill(tokenBox);
    tokenBox.hidden = true;
  }

  function showToken(clientName, drawn) {
    dismissToken();
    const copyMsg = messageArea();
    const input = h('input', {
      id: 'token-text',
      type: 'text',
      readonly: true,
      autocomplete: 'off',
      spellcheck: 'false',
      value: drawn.token,
      'aria-describedby': 'token-box-warning',
    });
    const copy = async () => {
      try {
        if (navigator.clipboard && window.isSecureContext) {
          await navigator.clipboard.writeText(input.value);
        } else {
          input.select();
          if (!document.execCommand('copy')) throw new Error('the browser refused');
        }
        say(copyMsg, 'ok', 'Copied to the clipboard.');
      } catch (err) {
        input.select();
        say(copyMsg, 'error', `Could not copy it (${err.message}): it is selected, copy it by hand.`);
      }
    };
    fill(
      tokenBox,
      h('h2', { id: 'token-box-title' }, `New token for ${clientName}`),
      h(
        'p',
        { id: 'token-box-warning', class: 'warning' },
        'This token will not be shown again: copy it now. The server keeps only its SHA-256; a lost token cannot be recovered, only replaced by drawing another.',
      ),
      h('div', { class: 'field token-field' }, h('label', { for: 'token-text' }, `Token ${drawn.id} (Authorization: Bearer …)`), input),
      h(
        'div',
        { class: 'actions' },
        h('button', { type: 'button', id: 'token-copy', onclick: copy }, 'Copy'),
        h('button', { type: 'button', id: 'token-dismiss', class: 'secondary', onclick: dismissToken }, 'I have copied it, hide it'),
      ),
      copyMsg,
    );
    tokenBox.hidden = false;
    tokenBox.scrollIntoView({ block: 'nearest' });
    input.focus();
    input.select();
  }

  function tokenList(c) {
    if (c.configured) return h('span', { class: 'muted' }, 'its token is set on the command line');
    if (!c.tokens.length) return h('span', { class: 'muted' }, 'none');
    return h(
      'ul',
      { class: 'tokens' },
      c.tokens.map((t) =>
        h(
          'li',
          { dataset: { token: t.id, revoked: t.revoked_at ? 'yes' : 'no' } },
          h('code', { title: t.id }, t.id.slice(0, 8)),
          ' · created ',
          whenShort(t.created_at),
          t.revoked_at
            ? [' · ', h('span', { class: 'badge bad' }, 'revoked'), ' ', whenShort(t.revoked_at)]
            : [
                ' ',
                h('span', { class: 'badge ok' }, 'live'),
                ' ',
                c.deleted_at
                  ? null
                  : h('button', { type: 'button', class: 'danger small', onclick: () => revoke(c, t), 'aria-label': `Revoke token ${t.id} of ${c.name}` }, 'Revoke'),
              ],
        ),
      ),
    );
  }

  function state(c) {
    if (c.configured) return h('span', { class: 'badge' }, 'configured');
    if (c.deleted_at) return [h('span', { class: 'badge bad' }, 'deleted'), ' ', whenShort(c.deleted_at)];
    return h('span', { class: 'badge ok' }, 'stored');
  }

  const table = sortableTable({
    caption: 'Principals: configured on the command line first, then stored clients',
    sortKey: 'order',
    empty: 'No principals.',
    rowProps: (c) => ({ dataset: { id: c.id, name: c.name, configured: c.configured ? 'yes' : 'no' } }),
    columns: [
      { key: 'order', label: 'Name', value: (c) => `${c.configured ? 0 : 1} ${c.name}`, cell: (c) => c.name },
      { key: 'scope', label: 'Scope', value: (c) => c.scope },
      { key: 'state', label: 'Kind', value: (c) => (c.configured ? 'configured' : c.deleted_at ? 'deleted' : 'stored'), cell: state },
      { key: 'created', label: 'Created', nowrap: true, value: (c) => c.created_at ?? '', cell: (c) => (c.created_at ? whenShort(c.created_at) : '—') },
      { key: 'tokens', label: 'Tokens', cell: tokenList },
      {
        key: 'actions',
        label: 'Actions',
        cell: (c) =>
          c.configured
            ? h('span', { class: 'muted' }, 'not editable here')
            : c.deleted_at
              ? h('span', { class: 'muted' }, 'deleted')
              : h(
                  'div',
                  { class: 'actions' },
                  h('button', { type: 'button', class: 'secondary', onclick: () => draw(c), 'aria-label': `Draw another token for ${c.name}` }, 'New token'),
                  h('button', { type: 'button', class: 'danger', onclick: () => remove(c), 'aria-label': `Delete the client ${c.name}` }, 'Delete'),
                ),
      },
    ],
  });

  async function load() {
    try {
      const { clients } = await api('GET', '/v1/clients');
      table.setRows(clients);
    } catch (err) {
      say(listMsg, 'error', `Could not load the clients: ${errorWords(err)}`);
    }
  }

  async function draw(c) {
    try {
      const drawn = await api('POST', path`/v1/clients/${c.id}/tokens`);
      showToken(c.name, drawn);
      say(listMsg, 'ok', `Drew another token for “${c.name}”. Its other tokens work until they are revoked.`);
      await load();
    } catch (err) {
      say(listMsg, 'error', `Could not draw a token: ${errorWords(err)}`);
    }
  }

  async function revoke(c, t) {
    const ok = await confirmDialog(
      `Revoke a token of ${c.name}?`,
      `Token ${t.id} of “${c.name}” (created ${when(t.created_at)}) is refused from its next request on every server, and the streams opened with it are closed. This cannot be undone.`,
      'Revoke',
    );
    if (!ok) return;
    try {
      await api('DELETE', path`/v1/clients/${c.id}/tokens/${t.id}`);
      say(listMsg, 'ok', `Revoked token ${t.id} of “${c.name}”.`);
      await load();
    } catch (err) {
      say(listMsg, 'error', `Could not revoke it: ${errorWords(err)}`);
    }
  }

  async function remove(c) {
    const n = live(c.tokens).length;
    const ok = await confirmDialog(
      `Delete the client ${c.name}?`,
      `“${c.name}” will be deleted: its ${n} live token${n === 1 ? ' is' : 's are'} revoked and its streams closed. Its calibrations stay (erase them by user on the Calibrations page) and its name stays taken.`,
      'Delete',
    );
    if (!ok) return;
    try {
      await api('DELETE', path`/v1/clients/${c.id}`);
      say(listMsg, 'ok', `Deleted the client “${c.name}”.`);
      await load();
    } catch (err) {
      say(listMsg, 'error', `Could not delete it: ${errorWords(err)}`);
    }
  }

  // Creating one.
  const createMsg = messageArea();
  const form = h(
    'form',
    { class: 'card', 'aria-labelledby': 'client-new-title' },
    h('h2', { id: 'client-new-title' }, 'New client'),
    h('p', {}, 'A program that calls the API with a token of its own. Once any client has a live token, the client routes need a token.'),
    h(
      'div',
      { class: 'row' },
      field('Name', { name: 'name', required: true, autocomplete: 'off', spellcheck: 'false' }),
      field('Scope', { name: 'scope' }, 'select'),
    ),
    h('button', { type: 'submit' }, 'Create client'),
    createMsg,
  );
  fill(form.elements.scope, SCOPES.map((s) => h('option', { value: s.name }, `${s.name} (${s.summary})`)));
  form.addEventListener('submit', async (e) => {
    e.preventDefault();
    const name = form.elements.name.value.trim();
    if (!name) return;
    say(createMsg, 'info', 'Creating…');
    try {
      const { client, token: drawn } = await api('POST', '/v1/clients', { name, scope: form.elements.scope.value });
      say(createMsg, 'ok', `Created the client “${client.name}” (${client.scope}).`);
      form.elements.name.value = '';
      showToken(client.name, drawn);
      await load();
    } catch (err) {
      say(createMsg, 'error', `The server refused the client: ${errorWords(err)}`);
    }
  });

  root.append(h('h1', {}, title), tokenBox, listMsg, h('div', { class: 'scroll' }, table.el), form);
  load();
  return dismissToken;
}
