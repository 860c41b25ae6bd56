// The panel's shell: sign-in, the page list and the hash router (#/page or #/page/arg).
// Each page module exports `title` and `mount(root, arg)`, which draws the page into
// root and returns a function that stops whatever it started (timers, sockets).

import { api, onTokenRefused, token } from './api.js';
import { errorWords, field, h, fill, messageArea, say } from './ui.js';
import * as basePersons from './base-persons.js';
import * as handSize from './hand-size.js';
import * as covariance from './covariance.js';
import * as calibrations from './calibrations.js';
import * as sessions from './sessions.js';
import * as live from './live.js';
import * as clients from './clients.js';
import * as audit from './audit.js';

const PAGES = {
  'base-persons': basePersons,
  'hand-size': handSize,
  covariance,
  calibrations,
  sessions,
  live,
  clients,
  audit,
};
const HOME = 'base-persons';

const main = document.getElementById('main');
const nav = document.getElementById('nav');
const signOut = document.getElementById('sign-out');
let unmount = () => {};

function route() {
  const [name, ...rest] = location.hash.replace(/^#\/?/, '').split('/');
  return { name: PAGES[name] ? name : HOME, arg: rest.length ? decodeURIComponent(rest.join('/')) : undefined };
}

function show() {
  unmount();
  unmount = () => {};
  if (!token.get()) {
    signIn();
    return;
  }
  const { name, arg } = route();
  const page = PAGES[name];
  nav.hidden = false;
  signOut.hidden = false;
  for (const a of nav.querySelectorAll('a')) {
    if (a.dataset.page === name) a.setAttribute('aria-current', 'page');
    else a.removeAttribute('aria-current');
  }
  document.title = `${page.title} · handfit admin`;
  fill(main);
  unmount = page.mount(main, arg) ?? (() => {});
}

/** Checks a token with an admin-only read; the server's refusal is shown as it is. */
function signIn(reason) {
  nav.hidden = true;
  signOut.hidden = true;
  document.title = 'Sign in · handfit admin';
  const msg = messageArea();
  const input = field('Admin token', {
    name: 'token',
    type: 'password',
    autocomplete: 'off',
    required: true,
    spellcheck: 'false',
  });
  const form = h(
    'form',
    { class: 'card signin', 'aria-labelledby': 'signin-title' },
    h('h1', { id: 'signin-title' }, 'Sign in'),
    h(
      'p',
      {},
      'Type the admin token this server was started with (',
      h('code', {}, '--admin-token'),
      ' or ',
      h('code', {}, 'HANDFIT_ADMIN_TOKEN'),
      '). It stays in this tab only and is sent in the Authorization header.',
    ),
    input,
    h('button', { type: 'submit' }, 'Sign in'),
    msg,
  );
  if (reason) say(msg, 'error', reason);
  form.addEventListener('submit', async (e) => {
    e.preventDefault();
    const value = form.elements.token.value.trim();
    if (!value) return;
    token.set(value);
    say(msg, 'info', 'Checking the token…');
    try {
      await api('GET', '/v1/sessions?limit=1', undefined, { checking: true });
      show();
    } catch (err) {
      token.clear();
      say(msg, 'error', describeRefusal(err));
      form.elements.token.select();
    }
  });
  fill(main, form);
  form.elements.token.focus();
}

function describeRefusal(err) {
  if (err.status === 403) return `Wrong admin token: the server refused it (“${err.detail}”).`;
  if (err.status === 401) return `The server wants an admin token: “${err.detail}”.`;
  return `Could not check the token: ${errorWords(err)}`;
}

onTokenRefused((err) => {
  token.clear();
  unmount();
  unmount = () => {};
  signIn(`${describeRefusal(err)} Sign in again.`);
});

fill(
  nav,
  Object.entries(PAGES).map(([name, page]) => h('a', { href: `#/${name}`, dataset: { page: name } }, page.title)),
);
signOut.addEventListener('click', () => {
  token.clear();
  unmount();
  unmount = () => {};
  signIn();
});
window.addEventListener('hashchange', show);
show();
