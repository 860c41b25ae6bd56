// Calibrations: the list (filtered by user) with each one's owner, one opened (mode,
// hand size, base persons and weights, extrapolation, normalization), creating one from
// a fist, deleting one, and erasing a user (every calibration and session record).

import { api, path } from './api.js';
import {
  confirmDialog,
  dropZone,
  errorWords,
  field,
  fill,
  h,
  messageArea,
  MODES,
  modeLabel,
  modeValue,
  motionLabel,
  num,
  parseSensors,
  readJson,
  say,
  sortableTable,
  when,
  whenShort,
} from './ui.js';

export const title = 'Calibrations';

const SENSORS = ['thumb', 'index', 'middle', 'ring', 'little'];
const SAMPLE_ANGLES = ['0', '30', '60', '90'];

/** The fist frames typed or pasted: one frame [5 numbers] or a list of frames. */
export function parseFist(text) {
  let value;
  try {
    value = JSON.parse(text);
  } catch (e) {
    throw new Error(`The fist is not JSON: ${e.message}`);
  }
  if (Array.isArray(value) && value.length && value.every((v) => typeof v === 'number')) value = [value];
  if (!Array.isArray(value) || !value.length || !value.every(Array.isArray)) {
    throw new Error('The fist must be one frame [5 numbers] or a list of frames [[5 numbers], ...].');
  }
  return value;
}

export function mount(root, openId) {
  const listMsg = messageArea();
  const detail = h('section', { class: 'card', hidden: true, id: 'calibration-detail', 'aria-live': 'polite' });
  let names = new Map();
  let basePersons = [];
  // The principals a calibration can be made for (GET /v1/clients).
  let clientList = [];
  // Principal id → name, for the owners.
  let owners = new Map();
  // The rows listed, by id: one calibration's own answer does not say its owner.
  let listed = new Map();

  /** A calibration's owner as shown: the principal's name, else its id; a dash for none. */
  function ownerLabel(c) {
    if (!c.owner) return '—';
    return owners.get(c.owner) ?? c.owner;
  }

  const table = sortableTable({
    caption: 'Calibrations, newest first',
    sortKey: 'created',
    descending: true,
    empty: 'No calibrations.',
    rowProps: (c) => ({ dataset: { id: c.id, user: c.user } }),
    columns: [
      { key: 'user', label: 'User', value: (c) => c.user },
      { key: 'owner', label: 'Owner', value: ownerLabel, cell: (c) => (c.owner ? h('span', { title: c.owner }, ownerLabel(c)) : h('span', { class: 'muted', title: 'made without a client token' }, '—')) },
      { key: 'mode', label: 'Mode', value: (c) => modeLabel(c.mode, names) },
      { key: 'hand', label: 'Hand size (cm)', numeric: true, value: (c) => c.hand_size_cm, cell: (c) => num(c.hand_size_cm, 2) },
      { key: 'extrapolated', label: 'Extrapolated', value: (c) => (c.extrapolated ? 'yes' : 'no') },
      { key: 'frames', label: 'Frames', value: (c) => (c.raw_frames ? 'raw' : 'normalized') },
      { key: 'created', label: 'Created', value: (c) => c.created_at, cell: (c) => whenShort(c.created_at) },
      {
        key: 'actions',
        label: 'Actions',
        cell: (c) =>
          h(
            'div',
            { class: 'actions' },
            h('button', { type: 'button', class: 'secondary', onclick: () => open(c.id), 'aria-label': `Open the calibration of ${c.user}` }, 'Open'),
            h('a', { class: 'button secondary', href: `#/live/${encodeURIComponent(c.id)}`, 'aria-label': `Watch ${c.user} live` }, 'Live'),
            h('button', { type: 'button', class: 'danger', onclick: () => remove(c), 'aria-label': `Delete the calibration of ${c.user}` }, 'Delete'),
          ),
      },
    ],
  });

  const filter = h(
    'form',
    { class: 'row filter', role: 'search' },
    field('User', { name: 'user', autocomplete: 'off', placeholder: 'all users' }),
    h('button', { type: 'submit', class: 'secondary' }, 'Filter'),
  );
  filter.addEventListener('submit', (e) => {
    e.preventDefault();
    load();
  });

  async function load() {
    try {
      const user = filter.elements.user.value.trim();
      const query = user ? `?user=${encodeURIComponent(user)}&limit=1000` : '?limit=1000';
      const [{ calibrations }, { base_persons: bps }, { clients }] = await Promise.all([
        api('GET', `/v1/calibrations${query}`),
        api('GET', '/v1/base-persons'),
        api('GET', '/v1/clients'),
      ]);
      basePersons = bps;
      clientList = clients;
      owners = new Map(clients.map((p) => [p.id, p.deleted_at ? `${p.name} (deleted)` : p.name]));
      names = new Map(bps.map((p) => [p.id, p.name]));
      listed = new Map(calibrations.map((c) => [c.id, c]));
      table.setRows(calibrations);
      fillFixedChoices();
      fillOwnerChoices();
      const n = calibrations.length;
      say(listMsg, 'info', user ? `${n} calibration${n === 1 ? '' : 's'} of “${user}”.` : '');
    } catch (err) {
      say(listMsg, 'error', `Could not load the calibrations: ${errorWords(err)}`);
    }
  }

  async function open(id) {
    try {
      const c = await api('GET', path`/v1/calibrations/${id}`);
      c.owner ??= listed.get(c.id)?.owner;
      const norm = c.normalization?.coefficients;
      fill(
        detail,
        h('h2', {}, `Calibration of ${c.user}`),
        h(
          'dl',
          { class: 'facts' },
          h('dt', {}, 'Mode'),
          h('dd', {}, modeLabel(c.mode, names)),
          h('dt', {}, 'Hand size'),
          h('dd', {}, `${num(c.hand_size_cm, 3)} cm, estimated from the fist (eq 3.1)`),
          h('dt', {}, 'Extrapolated'),
          h('dd', {}, c.extrapolated ? 'yes: the hand size lies outside the base persons’ range' : 'no'),
          h('dt', {}, 'Base persons'),
          h(
            'dd',
            {},
            h(
              'ul',
              {},
              c.base_persons.map((b) => h('li', {}, `${names.get(b.id) ?? `${b.id} (since deleted)`}, ${num(b.hand_size_cm, 2)} cm, weight ${num(b.weight, 4)}`)),
            ),
          ),
          h('dt', {}, 'Motions'),
          h('dd', {}, Object.keys(c.model.motions).map(motionLabel).join(', ')),
          h('dt', {}, 'Frames'),
          h('dd', {}, norm ? 'raw (0 to 4095), normalized by the server with s = N1 · raw + N2 (eq 2.6)' : 'normalized (MCP-equivalent degrees)'),
          h('dt', {}, 'Owner'),
          h('dd', {}, c.owner ? `${ownerLabel(c)} (${c.owner})` : 'none: made without a client token'),
          h('dt', {}, 'Created'),
          h('dd', {}, when(c.created_at)),
          h('dt', {}, 'Id'),
          h('dd', {}, h('code', {}, c.id)),
        ),
        norm
          ? h(
              'table',
              { class: 'data compact' },
              h('caption', {}, 'Normalization'),
              h('thead', {}, h('tr', {}, h('th', { scope: 'col' }, 'Sensor'), h('th', { scope: 'col', class: 'num' }, 'N1'), h('th', { scope: 'col', class: 'num' }, 'N2'))),
              h(
                'tbody',
                {},
                norm.map(([n1, n2], i) => h('tr', {}, h('th', { scope: 'row' }, SENSORS[i]), h('td', { class: 'num' }, n1.toPrecision(6)), h('td', { class: 'num' }, n2.toPrecision(6)))),
              ),
            )
          : null,
        h(
          'p',
          { class: 'actions' },
          h('a', { class: 'button', href: `#/live/${encodeURIComponent(c.id)}` }, 'Watch it live'),
          h('button', { type: 'button', class: 'danger', onclick: () => erase(c.user) }, `Erase the user ${c.user}…`),
        ),
      );
      detail.dataset.id = c.id;
      detail.hidden = false;
      detail.scrollIntoView({ block: 'nearest' });
    } catch (err) {
      say(listMsg, 'error', `Could not open the calibration: ${errorWords(err)}`);
    }
  }

  async function remove(c) {
    const ok = await confirmDialog(
      `Delete the calibration of ${c.user}?`,
      `The calibration of “${c.user}” (${num(c.hand_size_cm, 2)} cm, ${when(c.created_at)}) will be deleted. Live sessions on it finish with the model they hold.`,
      'Delete',
    );
    if (!ok) return;
    try {
      await api('DELETE', path`/v1/calibrations/${c.id}`);
      say(listMsg, 'ok', `Deleted the calibration of “${c.user}”.`);
      detail.hidden = true;
      await load();
    } catch (err) {
      say(listMsg, 'error', `Could not delete it: ${errorWords(err)}`);
    }
  }

  // Erasing a user: every calibration of that user name and their session records.
  const eraseMsg = messageArea();
  const eraseForm = h(
    'form',
    { class: 'card', 'aria-labelledby': 'cal-erase-title' },
    h('h2', { id: 'cal-erase-title' }, 'Erase a user'),
    h(
      'p',
      {},
      'Every calibration of the user, whoever made it, and the records of their sessions are erased in one step; live streams on them are closed. This cannot be undone.',
    ),
    h('div', { class: 'row' }, field('User', { name: 'user', required: true, autocomplete: 'off', spellcheck: 'false' }), h('button', { type: 'submit', class: 'danger' }, 'Erase user…')),
    eraseMsg,
  );
  eraseForm.addEventListener('submit', (e) => {
    e.preventDefault();
    const user = eraseForm.elements.user.value.trim();
    if (user) erase(user);
  });

  async function erase(user) {
    let count;
    try {
      const { calibrations } = await api('GET', `/v1/calibrations?user=${encodeURIComponent(user)}&limit=1000`);
      count = calibrations.length;
    } catch (err) {
      say(eraseMsg, 'error', `Could not look the user up: ${errorWords(err)}`);
      return;
    }
    const ok = await confirmDialog(
      `Erase the user ${user}?`,
      `Every calibration of “${user}” (${count} now) and the records of their sessions will be erased, and live streams on them closed. This cannot be undone.`,
      'Erase',
    );
    if (!ok) return;
    try {
      const erased = await api('DELETE', path`/v1/users/${user}`);
      const n = erased.calibrations.length;
      say(
        eraseMsg,
        'ok',
        `Erased “${erased.user}”: ${n} calibration${n === 1 ? '' : 's'} and ${erased.sessions} session record${erased.sessions === 1 ? '' : 's'}.`,
      );
      if (erased.calibrations.includes(detail.dataset.id)) detail.hidden = true;
      eraseForm.elements.user.value = '';
      eraseForm.scrollIntoView({ block: 'nearest' });
      await load();
    } catch (err) {
      say(eraseMsg, 'error', `Could not erase the user: ${errorWords(err)}`);
    }
  }

  // Creating one.
  const createMsg = messageArea();
  const modeSelect = field('Mode', { name: 'mode' }, 'select');
  const fixedSelect = field('Base person (fixed mode)', { name: 'fixed', disabled: true }, 'select');
  // Made for a client (a headset): it is then that client's to see and stream.
  const ownerSelect = field('For client', { name: 'owner' }, 'select');
  const fist = field(
    'Fist frames (JSON: [5 numbers] or a list of them, thumb first)',
    { name: 'fist', rows: 4, required: true, spellcheck: 'false', placeholder: '[[180.0, 255.0, 255.0, 245.0, 243.0]]' },
    'textarea',
  );
  const rawBox = h('input', { type: 'checkbox', name: 'raw', id: 'cal-raw' });
  const normMethod = field('Normalization from', { name: 'normMethod' }, 'select');
  const samples = SAMPLE_ANGLES.map((a) =>
    field(`Raw values at MCP ${a}° (5 numbers)`, { name: `s${a}`, autocomplete: 'off', placeholder: '610, 580, 600, 620, 590' }),
  );
  const coeffs = field('Coefficients (JSON: [[N1, N2] × 5])', { name: 'coefficients', rows: 2, spellcheck: 'false' }, 'textarea');
  const normBox = h(
    'fieldset',
    { class: 'norm', hidden: true },
    h('legend', {}, 'Normalization of the raw glove (eq 2.6)'),
    normMethod,
    h('div', { class: 'samples' }, samples),
    h('div', { class: 'coeffs', hidden: true }, coeffs),
  );

  const form = h(
    'form',
    { class: 'card', 'aria-labelledby': 'cal-new-title' },
    h('h2', { id: 'cal-new-title' }, 'New calibration'),
    h(
      'p',
      {},
      'One clenched fist of the user, pasted, or dropped as a file: a recording file gives its fist (normalized), a calibration body gives its fist and normalization.',
    ),
    h('div', { class: 'row' }, field('User', { name: 'user', required: true, autocomplete: 'off' }), modeSelect, fixedSelect, ownerSelect),
    fist,
    dropZone({ label: 'Fist from a file (JSON)', id: 'cal-file', onFile: (f) => fromFile(f) }),
    h('div', { class: 'check' }, rawBox, h('label', { for: 'cal-raw' }, 'Raw frames (0 to 4095): the server normalizes them')),
    normBox,
    h('button', { type: 'submit' }, 'Create calibration'),
    createMsg,
  );
  fill(form.elements.mode, MODES.map((m) => h('option', { value: m.name }, `${m.name} (${m.summary})`)));
  fill(form.elements.normMethod, h('option', { value: 'samples' }, 'samples at 0, 30, 60 and 90 degrees'), h('option', { value: 'coefficients' }, 'known coefficients'));

  function fillFixedChoices() {
    const sel = form.elements.fixed;
    const keep = sel.value;
    fill(sel, basePersons.map((p) => h('option', { value: p.id }, `${p.name} (${num(p.hand_size_cm, 2)} cm)`)));
    if (keep) sel.value = keep;
  }

  /** The admin (the panel's own), then every client not deleted, by name. */
  function fillOwnerChoices() {
    const sel = form.elements.owner;
    const keep = sel.value;
    fill(
      sel,
      h('option', { value: '' }, 'none: the admin’s own'),
      clientList.filter((c) => c.id !== 'config:admin' && !c.deleted_at).map((c) => h('option', { value: c.id }, `${c.name}${c.configured ? ' (configured)' : ''}`)),
    );
    if (keep && [...sel.options].some((o) => o.value === keep)) sel.value = keep;
  }

  function sync() {
    form.elements.fixed.disabled = !MODES.find((m) => m.name === form.elements.mode.value)?.basePerson;
    normBox.hidden = !rawBox.checked;
    const bySamples = form.elements.normMethod.value === 'samples';
    normBox.querySelector('.samples').hidden = !bySamples;
    normBox.querySelector('.coeffs').hidden = bySamples;
  }
  form.addEventListener('change', sync);

  async function fromFile(file) {
    try {
      const json = await readJson(file);
      let fistFrames;
      let normalization;
      if (Array.isArray(json)) fistFrames = json;
      else if (json && Array.isArray(json.fist)) {
        fistFrames = json.fist;
        normalization = json.normalization;
        if (json.user && !form.elements.user.value) form.elements.user.value = json.user;
        if (!json.user && json.name && !form.elements.user.value) form.elements.user.value = json.name;
      } else throw new Error(`${file.name} holds no fist: give a list of frames, a recording, or a calibration body.`);
      form.elements.fist.value = JSON.stringify(fistFrames);
      rawBox.checked = Boolean(normalization);
      if (normalization?.samples) {
        form.elements.normMethod.value = 'samples';
        for (const a of SAMPLE_ANGLES) form.elements[`s${a}`].value = (normalization.samples[a] ?? []).join(', ');
      } else if (normalization?.coefficients) {
        form.elements.normMethod.value = 'coefficients';
        form.elements.coefficients.value = JSON.stringify(normalization.coefficients);
      }
      sync();
      say(createMsg, 'info', `Fist of ${fistFrames.length} frames from ${file.name}${normalization ? ', with its normalization' : ''}.`);
    } catch (err) {
      say(createMsg, 'error', err.message);
    }
  }

  form.addEventListener('submit', async (e) => {
    e.preventDefault();
    let body;
    try {
      body = { user: form.elements.user.value, fist: parseFist(form.elements.fist.value) };
      body.mode = modeValue(form.elements.mode.value, form.elements.fixed.value);
      if (form.elements.owner.value) body.owner = form.elements.owner.value;
      if (rawBox.checked) {
        if (form.elements.normMethod.value === 'samples') {
          body.normalization = {
            samples: Object.fromEntries(SAMPLE_ANGLES.map((a) => [a, parseSensors(form.elements[`s${a}`].value, `The raw values at ${a}°`)])),
          };
        } else {
          body.normalization = { coefficients: JSON.parse(form.elements.coefficients.value) };
        }
      }
    } catch (err) {
      say(createMsg, 'error', err.message);
      return;
    }
    say(createMsg, 'info', 'Calibrating…');
    try {
      const c = await api('POST', '/v1/calibrations', body);
      say(createMsg, 'ok', `Calibrated “${c.user}”: hand size ${num(c.hand_size_cm, 2)} cm${c.extrapolated ? ' (extrapolated)' : ''}.`);
      await load();
      await open(c.id);
    } catch (err) {
      say(createMsg, 'error', `The server refused the calibration: ${errorWords(err)}`);
    }
  });

  root.append(h('h1', {}, title), filter, listMsg, h('div', { class: 'scroll' }, table.el), detail, form, eraseForm);
  sync();
  load().then(() => openId && open(openId));
  return () => {};
}
