// The hand-size model: the base persons' fist totals against their hand sizes, the
// fitted line h = a · S_total + b (eq 3.1 of METHOD.md), and each calibration's user
// on that line at the hand size estimated for them.

import { api } from './api.js';
import { errorWords, fill, h, messageArea, num, say, svg, ticks, when } from './ui.js';

export const title = 'Hand size';

/** Room around the plot for the tick labels and the axis titles, in px. */
const M = { left: 64, right: 16, top: 16, bottom: 52 };
/** Where a base person's name may go, tried in turn: offset from the point and anchor. */
const LABEL_SPOTS = [
  [9, -9, 'start'],
  [9, 17, 'start'],
  [-9, -9, 'end'],
  [-9, 17, 'end'],
  [11, 4, 'start'],
  [-11, 4, 'end'],
  [0, -12, 'middle'],
  [0, 22, 'middle'],
];

/** The chart's height for a width: wide and not too tall, not too flat on a phone. */
function heightFor(width) {
  return Math.round(Math.min(520, Math.max(300, width * 0.45)));
}

/** The chart, W px wide: drawn at the size it is shown, so text is at its CSS size. */
function chart(model, users, W) {
  const H = heightFor(W);
  const xs = [...model.points.map((p) => p.fist_total), ...users.map((u) => u.fist_total)];
  const ys = [...model.points.map((p) => p.hand_size_cm), ...users.map((u) => u.hand_size_cm)];
  const pad = (lo, hi, f) => [lo - (hi - lo || 1) * f, hi + (hi - lo || 1) * f];
  const [x0, x1] = pad(Math.min(...xs), Math.max(...xs), 0.08);
  const [y0, y1] = pad(Math.min(...ys), Math.max(...ys), 0.12);
  const sx = (x) => M.left + ((x - x0) / (x1 - x0)) * (W - M.left - M.right);
  const sy = (y) => H - M.bottom - ((y - y0) / (y1 - y0)) * (H - M.top - M.bottom);
  const line = (x) => model.a * x + model.b;

  const grid = [
    ...ticks(x0, x1, Math.max(3, Math.min(10, Math.round(W / 110)))).map((t) =>
      svg('g', { class: 'tick' }, svg('line', { x1: sx(t), x2: sx(t), y1: M.top, y2: H - M.bottom }), svg('text', { x: sx(t), y: H - M.bottom + 18, 'text-anchor': 'middle' }, t)),
    ),
    ...ticks(y0, y1).map((t) =>
      svg('g', { class: 'tick' }, svg('line', { x1: M.left, x2: W - M.right, y1: sy(t), y2: sy(t) }), svg('text', { x: M.left - 8, y: sy(t) + 4, 'text-anchor': 'end' }, t)),
    ),
  ];
  return svg(
    'svg',
    { viewBox: `0 0 ${W} ${H}`, width: W, height: H, class: 'chart', role: 'img', 'aria-labelledby': 'hs-chart-title' },
    svg('title', { id: 'hs-chart-title' }, `Hand size against fist total: ${model.points.length} base persons, ${users.length} users`),
    grid,
    svg('line', { class: 'fit', x1: sx(x0), y1: sy(line(x0)), x2: sx(x1), y2: sy(line(x1)) }),
    svg('text', { class: 'axis', x: (M.left + W - M.right) / 2, y: H - 10, 'text-anchor': 'middle' }, 'fist total S_total (sum of the five normalized fist values)'),
    svg('text', { class: 'axis', x: 16, y: (M.top + H - M.bottom) / 2, 'text-anchor': 'middle', transform: `rotate(-90 16 ${(M.top + H - M.bottom) / 2})` }, 'hand size (cm)'),
    users.map((u) =>
      svg(
        'g',
        { class: 'user', 'data-name': u.user },
        svg('path', { d: `M ${sx(u.fist_total)} ${sy(u.hand_size_cm) - 7} l 7 7 l -7 7 l -7 -7 z` }),
        svg('title', {}, `${u.user}: ${num(u.hand_size_cm, 2)} cm${u.extrapolated ? ' (extrapolated)' : ''}`),
      ),
    ),
    model.points.map((p) =>
      svg(
        'g',
        { class: 'base', 'data-name': p.name },
        svg('circle', { cx: sx(p.fist_total), cy: sy(p.hand_size_cm), r: 6 }),
        svg('text', { x: sx(p.fist_total) + LABEL_SPOTS[0][0], y: sy(p.hand_size_cm) + LABEL_SPOTS[0][1] }, p.name),
        svg('title', {}, `${p.name}: fist total ${num(p.fist_total, 2)}, ${num(p.hand_size_cm, 2)} cm`),
      ),
    ),
  );
}

const overlap = (a, b) =>
  Math.max(0, Math.min(a.x + a.width, b.x + b.width) - Math.max(a.x, b.x)) * Math.max(0, Math.min(a.y + a.height, b.y + b.height) - Math.max(a.y, b.y));

/**
 * Puts each base person's name beside its point where it stays inside the chart and
 * covers the fewest other names and marks, then moves any text still sticking out
 * back in. Needs the chart in the page: it measures the text as drawn.
 */
function placeLabels(chartEl) {
  const [, , W, H] = chartEl.getAttribute('viewBox').split(' ').map(Number);
  const marks = [...chartEl.querySelectorAll('g.base circle, g.user path')].map((m) => m.getBBox());
  const placed = [];
  for (const g of chartEl.querySelectorAll('g.base')) {
    const circle = g.querySelector('circle');
    const text = g.querySelector('text');
    const cx = Number(circle.getAttribute('cx'));
    const cy = Number(circle.getAttribute('cy'));
    let best = null;
    for (const [dx, dy, anchor] of LABEL_SPOTS) {
      text.setAttribute('x', cx + dx);
      text.setAttribute('y', cy + dy);
      text.setAttribute('text-anchor', anchor);
      const b = text.getBBox();
      const outside = b.x < 1 || b.y < 1 || b.x + b.width > W - 1 || b.y + b.height > H - M.bottom;
      const covered = [...placed, ...marks].reduce((sum, r) => sum + overlap(b, r), 0);
      const score = (outside ? 1e9 : 0) + covered;
      if (!best || score < best.score) best = { score, dx, dy, anchor, box: b };
      if (score === 0) break;
    }
    text.setAttribute('x', cx + best.dx);
    text.setAttribute('y', cy + best.dy);
    text.setAttribute('text-anchor', best.anchor);
    placed.push(best.box);
  }
  for (const text of chartEl.querySelectorAll('text:not([transform])')) {
    const b = text.getBBox();
    const shiftX = b.x < 1 ? 1 - b.x : Math.min(0, W - 1 - (b.x + b.width));
    const shiftY = b.y < 1 ? 1 - b.y : Math.min(0, H - 1 - (b.y + b.height));
    if (shiftX) text.setAttribute('x', Number(text.getAttribute('x')) + shiftX);
    if (shiftY) text.setAttribute('y', Number(text.getAttribute('y')) + shiftY);
  }
}

export function mount(root) {
  const msg = messageArea();
  const body = h('div');
  root.append(h('h1', {}, 'Hand-size model'), msg, body);
  // The chart is drawn as wide as its card, and again when the card's width changes.
  const box = h('div', { class: 'chart-box' });
  let drawn = null;
  let drawnWidth = 0;
  const resized = new ResizeObserver(() => draw());
  function draw() {
    const width = Math.floor(box.clientWidth);
    if (!drawn || width < 50 || width === drawnWidth) return;
    drawnWidth = width;
    const el = chart(drawn.model, drawn.users, width);
    fill(box, el);
    placeLabels(el);
  }

  (async () => {
    try {
      const model = await api('GET', '/v1/hand-size-model');
      const { calibrations } = await api('GET', '/v1/calibrations?limit=1000');
      // Calibrations keep the hand size estimated from their fist, not the fist: each
      // user is put on the current line at that hand size.
      const users = calibrations.map((c) => ({ ...c, fist_total: (c.hand_size_cm - model.b) / model.a }));
      fill(
        body,
        h(
          'p',
          { class: 'equation' },
          `h = ${model.a.toPrecision(6)} · S_total + ${model.b.toPrecision(6)}   (eq 3.1, R² = ${model.r2.toFixed(4)}, ${model.points.length} base persons)`,
        ),
        h(
          'figure',
          { class: 'card' },
          box,
          h(
            'figcaption',
            {},
            h('span', { class: 'key base' }, '●'),
            ' base persons (their mean fist) · ',
            h('span', { class: 'key user' }, '◆'),
            ' users of calibrations, placed on the line at the hand size estimated for them · line: the fitted model',
          ),
        ),
        h(
          'div',
          { class: 'scroll' },
          h(
            'table',
            { class: 'data' },
            h('caption', {}, 'Points of the chart'),
            h(
              'thead',
              {},
              h('tr', {}, ['Who', 'Kind', 'Fist total', 'Hand size (cm)', 'Line gives (cm)', 'Note'].map((t) => h('th', { scope: 'col' }, t))),
            ),
            h(
              'tbody',
              {},
              model.points.map((p) =>
                h(
                  'tr',
                  {},
                  h('td', {}, p.name),
                  h('td', {}, 'base person'),
                  h('td', { class: 'num' }, num(p.fist_total, 2)),
                  h('td', { class: 'num' }, num(p.hand_size_cm, 2)),
                  h('td', { class: 'num' }, num(model.a * p.fist_total + model.b, 2)),
                  h('td', {}, ''),
                ),
              ),
              users.map((u) =>
                h(
                  'tr',
                  {},
                  h('td', {}, u.user),
                  h('td', {}, 'user'),
                  h('td', { class: 'num' }, num(u.fist_total, 2)),
                  h('td', { class: 'num' }, num(u.hand_size_cm, 2)),
                  h('td', { class: 'num' }, '—'),
                  h('td', {}, `${u.extrapolated ? 'extrapolated; ' : ''}calibrated ${when(u.created_at)}`),
                ),
              ),
            ),
          ),
        ),
      );
      drawn = { model, users };
      draw();
      resized.observe(box);
    } catch (err) {
      say(msg, 'error', `No hand-size model: ${errorWords(err)}`);
    }
  })();
  return () => resized.disconnect();
}
