// The live hand view: a calibration and a recording (a bundled one, or a file dropped
// here) are streamed over the WebSocket at the glove's rate, and each answer is drawn:
// the hand in 3D from the joints the server sends with it (hand3d.js; the stream's
// config asks for the angles and one joint layout, of the hand chosen here, and for the
// estimator chosen), the motions' ratios as bars, the joints the server clamped into
// their anatomical range, and, when the recording holds true angles, a sketch of the
// estimated angles beside the true ones (hand.js) and the running error. Its
// enrollment card lists the calibration's model motions and enrolls the recording's
// trials of them into it (docs/enrollment.md).

import { ApiError, api, openStream, path } from './api.js';
import { FINGER_NAMES, VIEWS, bounds, drawHand, extent, union } from './hand.js';
import { HandView, LAYOUTS } from './hand3d.js';
import { dropZone, errorWords, field, fill, h, messageArea, modeLabel, modeName, motionLabel, num, readJson, say, svg, when } from './ui.js';

export const title = 'Live';

/** Recordings carry no clock; the simulator and most gloves run at 75 Hz. */
const DEFAULT_RATE_HZ = 75;
/** Frames sent and not yet answered, at most: the server answers each in order. */
const MAX_IN_FLIGHT = 32;
/** Frames sent at most per timer tick, so that a late tick does not burst. */
const MAX_BURST = 8;
const SPEEDS = [0.25, 0.5, 1, 2, 4];
/**
 * Frames per second sent at most, whatever the rate and speed chosen (up to 500 x 4): a
 * server closes a stream that sends faster than its --ws-max-frame-rate, 1000 by
 * default, with 4029.
 */
const MAX_SEND_HZ = 1000;
/**
 * Estimators the view may switch to; '' keeps the calibration's own. The others need
 * what a recording does not give (object_shape an object's size) or a calibration of
 * their own kind (adaptive).
 */
const ESTIMATORS = [
  ['', 'the calibration’s own'],
  ['likelihood', 'likelihood'],
  ['euclidean', 'euclidean'],
  ['correlation', 'correlation (a line per joint)'],
];
/** The estimator the server runs for a calibration of each mode; any other: likelihood. */
const OWN_ESTIMATOR = { blend: 'blend', enrolled: 'blend', adaptive: 'adaptive' };
/** The names of each finger's three measured joints, [j1, j2, j3] (thumb first). */
const JOINT_NAMES = [['IP', 'MCP', 'CMC'], ['DIP', 'PIP', 'MCP'], ['DIP', 'PIP', 'MCP'], ['DIP', 'PIP', 'MCP'], ['DIP', 'PIP', 'MCP']];

/**
 * What to perform for each representative motion, in the words of the bridge's
 * enrollment (docs/gloves.md); a motion without words here is named alone.
 */
const MOTION_WORDS = {
  standard: 'close the hand round a cylinder, as if grasping a bottle',
  lateral_contact: 'key grip: the thumb’s pad on the side of the index finger',
  tripod: 'thumb, index and middle fingertips together, as if holding a pen',
  parallel_extension: 'fingers straight and together, the thumb against them, as if holding a card',
};

/** One line on performing a motion once (docs/enrollment.md, What to perform). */
export function motionInstruction(name) {
  const what = MOTION_WORDS[name] ?? `perform the ${motionLabel(name)} motion`;
  return `Start open and relaxed, then ${what}, at a natural pace; stop when it is complete.`;
}

/**
 * Trials a calibration holds for a motion: the enrollment answer's count, else the
 * stored model's enrolled trials (GET), else none.
 */
export function heldTrials(cal, motion) {
  const n = cal?.enrollment?.trials?.[motion];
  if (Number.isInteger(n)) return n;
  const kept = cal?.model?.enrollment?.trials?.[motion];
  return Array.isArray(kept) ? kept.length : 0;
}

/** Answers that may not have reached the server's write: the same request may be sent again. */
function retryable(err) {
  return !(err instanceof ApiError) || err.status === 0 || err.status === 408 || err.status === 429 || err.status >= 500;
}

/** "index MCP": a `[finger, joint]` pair as the server numbers them. */
export function jointName([finger, joint]) {
  return `${FINGER_NAMES[finger] ?? `finger ${finger}`} ${JOINT_NAMES[finger]?.[joint] ?? `joint ${joint}`}`;
}

/**
 * The frames of a recording, motion by motion and trial by trial: [{s, angles,
 * motion, trial}]. A bare list of sensor vectors gives frames without true angles.
 */
export function framesOf(source, motion) {
  if (Array.isArray(source)) {
    return source.map((s) => ({ s, angles: null, motion: null, trial: null }));
  }
  const out = [];
  for (const [name, trials] of Object.entries(source.motions ?? {})) {
    if (motion && name !== motion) continue;
    trials.forEach((trial, t) => {
      for (const f of trial) out.push({ s: f.s, angles: f.angles ?? null, motion: name, trial: t + 1 });
    });
  }
  return out;
}

/** Sum of |estimate − truth| over the 15 joints. */
function absError(est, truth) {
  let sum = 0;
  for (let f = 0; f < 5; f += 1) for (let j = 0; j < 3; j += 1) sum += Math.abs(est[f][j] - truth[f][j]);
  return sum;
}

export function mount(root, calibrationArg) {
  const msg = messageArea();
  let source = null; // the recording (or frame list) chosen
  let sourceName = '';
  let frames = [];
  let calibrations = [];

  // Session state.
  let ws = null;
  let state = 'idle'; // idle, connecting, playing, paused, finished, closed
  let next = 0;
  let answered = 0;
  let errSum = 0;
  let errCount = 0;
  let errorFrames = 0;
  let last = null;
  let clock = { t0: 0, sent: 0 };
  let timer = null;
  let frameRequest = null;
  let stepWhenOpen = false;
  let fitted = { view: null, box: null }; // the picture's box (cm), see render()
  // What each message sent waits for, in order ('config' or a frame's seq): the server
  // answers every message in turn.
  let pending = [];
  // The joint settings the server acknowledged; answers after the ack are drawn so.
  let inForce = null;

  // Controls.
  const calField = field('Calibration', { name: 'calibration' }, 'select');
  const bundledField = field('Bundled recording', { name: 'bundled' }, 'select');
  const motionField = field('Motion', { name: 'motion' }, 'select');
  const rateField = field('Rate (frames/s)', { name: 'rate', type: 'number', min: 1, max: 500, step: 1, value: String(DEFAULT_RATE_HZ) });
  const speedField = field('Speed', { name: 'speed' }, 'select');
  const viewField = field('Angle sketch', { name: 'view' }, 'select');
  const estimatorField = field('Estimator', { name: 'estimator' }, 'select');
  const startBtn = h('button', { type: 'button', id: 'live-start' }, 'Start');
  const pauseBtn = h('button', { type: 'button', class: 'secondary', id: 'live-pause', disabled: true }, 'Pause');
  const stepBtn = h('button', { type: 'button', class: 'secondary', id: 'live-step' }, 'Step');
  const stopBtn = h('button', { type: 'button', class: 'secondary', id: 'live-stop', disabled: true }, 'Stop');
  const fistBtn = h('button', { type: 'button', class: 'secondary', id: 'live-calibrate', disabled: true }, 'Calibrate from this recording’s fist');
  const sourceInfo = h('p', { class: 'muted', id: 'live-source' }, 'No recording chosen.');

  const controls = h(
    'form',
    { class: 'card', 'aria-labelledby': 'live-setup' },
    h('h2', { id: 'live-setup' }, 'What to stream'),
    h('div', { class: 'row' }, bundledField, dropZone({ label: 'Or a recording file (JSON)', id: 'live-file', onFile: fromFile })),
    sourceInfo,
    h('div', { class: 'row' }, calField, fistBtn),
    h('div', { class: 'row' }, motionField, rateField, speedField, estimatorField, viewField),
    h('div', { class: 'actions' }, startBtn, pauseBtn, stepBtn, stopBtn),
  );
  controls.addEventListener('submit', (e) => e.preventDefault());
  fill(speedField.querySelector('select'), SPEEDS.map((s) => h('option', { value: s }, `${s}×`)));
  controls.elements.speed.value = '1';
  fill(viewField.querySelector('select'), Object.entries(VIEWS).map(([k, v]) => h('option', { value: k }, v.label)));
  fill(estimatorField.querySelector('select'), ESTIMATORS.map(([k, label]) => h('option', { value: k }, label)));

  // The view.
  const status = h('p', { id: 'live-status', dataset: { state } }, 'Not streaming.');
  const errorText = h('p', { id: 'live-error', class: 'error-figure' }, '');
  const canvas = h('canvas', { class: 'hand3d', id: 'live-hand3d', tabindex: 0, role: 'img' });
  const handRadios = ['right', 'left'].map((hand) => {
    const id = `live-hand-${hand}`;
    return h(
      'span',
      { class: 'choice' },
      h('input', { type: 'radio', name: 'hand', id, value: hand, checked: hand === 'right' }),
      h('label', { for: id }, `${hand[0].toUpperCase()}${hand.slice(1)}`),
    );
  });
  const handChoice = h('fieldset', { class: 'inline', id: 'live-hand' }, h('legend', {}, 'Hand'), handRadios);
  const layoutField = field('Joints', { name: 'layout' }, 'select');
  const resetBtn = h('button', { type: 'button', class: 'secondary', id: 'live-reset-view' }, 'Reset view');
  const viewControls = h('form', { class: 'view-controls', 'aria-label': 'the 3D view' }, handChoice, layoutField, resetBtn);
  viewControls.addEventListener('submit', (e) => e.preventDefault());
  fill(viewControls.elements.layout, Object.entries(LAYOUTS).map(([k, v]) => h('option', { value: k }, v.label)));
  const turnText = h('span', { id: 'live-turn' });
  const handView = new HandView(canvas, { onTurn: () => showTurn() });
  const clampedText = h('p', { id: 'live-clamped', class: 'clamped-list' });
  const picture = svg('svg', { class: 'hands', role: 'img', 'aria-label': 'the estimated hand and the true hand' });
  const ratios = h('div', { class: 'ratios', id: 'live-ratios', 'aria-label': 'share of each motion' });
  const anglesBody = h('tbody');
  const anglesTable = h(
    'details',
    {},
    h('summary', {}, 'Joint angles of the last frame'),
    h(
      'table',
      { class: 'data compact', id: 'live-angles' },
      h('thead', {}, h('tr', {}, ['Finger', 'j1 est', 'j2 est', 'j3 est', 'j1 true', 'j2 true', 'j3 true'].map((t) => h('th', { scope: 'col' }, t)))),
      anglesBody,
    ),
  );
  const viewCard = h(
    'section',
    { class: 'card live' },
    h('h2', {}, 'Hand'),
    status,
    errorText,
    h(
      'div',
      { class: 'live-grid' },
      h(
        'figure',
        { class: 'hand3d' },
        canvas,
        viewControls,
        h(
          'figcaption',
          {},
          'The server’s joints (metres, in the wrist’s frame), each a disc of its radius, the bones as thick as their joints; ',
          h('span', { class: 'key clamped' }, '●'),
          ' a joint whose angle was clamped into its anatomical range. Drag the hand or use the arrow keys to turn it: ',
          turnText,
          '.',
        ),
      ),
      h('div', {}, ratios, clampedText),
    ),
    h(
      'div',
      { class: 'live-grid sketch' },
      h(
        'figure',
        {},
        picture,
        h('figcaption', {}, 'The angles sketched on a model hand: ', h('span', { class: 'key est' }, '■'), ' estimate  ', h('span', { class: 'key truth' }, '■'), ' true angles (from the recording)'),
      ),
      anglesTable,
    ),
  );

  // Enrollment: the chosen calibration's model motions, and the recording's trials of them.
  const enrollMsg = messageArea();
  enrollMsg.id = 'live-enroll-msg';
  const enrollStatus = h('p', { id: 'live-enroll-status' }, 'No calibration chosen.');
  const enrollBody = h('tbody');
  const enrollOther = h('p', { class: 'muted', id: 'live-enroll-other' });
  const enrollBtn = h('button', { type: 'button', id: 'live-enroll', disabled: true }, 'Enroll with this recording’s trials');
  const enrollCard = h(
    'section',
    { class: 'card', id: 'live-enrollment', 'aria-labelledby': 'live-enroll-title' },
    h('h2', { id: 'live-enroll-title' }, 'Enrollment'),
    h(
      'p',
      { class: 'muted' },
      'Teaches the calibration this user’s own motions: one trial of each motion of its model, each started with the hand open and relaxed, performed at a natural pace and stopped when complete. The button sends the chosen recording’s trials (their sensor values only).',
    ),
    enrollStatus,
    h(
      'div',
      { class: 'scroll' },
      h(
        'table',
        { class: 'data compact', id: 'live-enroll-motions' },
        h('caption', {}, 'The model’s motions'),
        h('thead', {}, h('tr', {}, ['Motion', 'What to perform', 'Trials held', 'In this recording'].map((t) => h('th', { scope: 'col' }, t)))),
        enrollBody,
      ),
    ),
    enrollOther,
    h('div', { class: 'actions' }, enrollBtn),
    enrollMsg,
  );
  // The calibration as GET gives it (or as the enrollment answered it), for the card.
  let enrollCal = null;
  let enrollLoads = 0; // the latest load wins when the choice changes quickly
  let enrolling = false;
  // Trials of this recording sent to each calibration: `${calibration}\n${motion}` → how
  // many. A click sends, per motion, the first trial not sent yet (in the recording's
  // order), so that clicking again adds the next trial rather than the same one twice;
  // a new recording starts again from its first trials.
  let sentTrials = new Map();
  // The request of a click whose answer did not come back (a dropped connection, 503):
  // the next click sends it again with its key, and the server enrolls it once.
  let unanswered = null;

  root.append(h('h1', {}, 'Live hand view'), msg, controls, viewCard, enrollCard);
  handView.draw();

  function showTurn() {
    turnText.textContent = `turned ${Math.round(handView.yaw)}°, tilted ${Math.round(handView.view.pitch)}°`;
  }

  /**
   * The settings this view asks for: the angles, one joint layout, a hand, and the
   * estimator chosen when it is not the one in force (left out, the server keeps the
   * estimator and its state). A session starts with the calibration's own, which the
   * server names as OWN_ESTIMATOR says.
   */
  function wanted(opening = false) {
    let estimator = controls.elements.estimator.value;
    if (!estimator && !opening) estimator = OWN_ESTIMATOR[modeName(selectedCalibration()?.mode)] ?? 'likelihood';
    if (!opening && inForce && estimator === inForce.estimator) estimator = '';
    return { ...(estimator ? { estimator } : {}), output: ['angles', viewControls.elements.layout.value], hand: viewControls.elements.hand.value };
  }

  /** Asks the open session for the settings wanted, for the frames sent after. */
  function sendConfig(opening = false) {
    if (!ws || ws.readyState !== WebSocket.OPEN) return;
    ws.send(JSON.stringify({ type: 'config', ...wanted(opening) }));
    pending.push('config');
  }

  function onConfigAnswer(m) {
    if (m.type === 'config') {
      inForce = { estimator: m.estimator, output: m.output ?? ['angles'], hand: m.hand ?? 'right' };
      status.dataset.estimator = m.estimator ?? '';
      const layout = inForce.output.find((o) => o in LAYOUTS);
      if (!layout) {
        handView.clear('The server sends no joints this view can draw.');
        say(msg, 'error', `The server acknowledged output ${JSON.stringify(inForce.output)}: no joints this view draws.`);
      }
    } else {
      // A refused config changes nothing: what was in force stays so.
      if (!inForce) handView.clear('The server refused the joints’ settings.');
      say(msg, 'error', `The server refused the settings asked for (${m.code}): ${m.detail}.${inForce ? ' Those of before stay in force.' : ' The angles are still shown.'}`);
    }
  }

  function setState(s, text) {
    state = s;
    status.dataset.state = s;
    const connected = s === 'playing' || s === 'paused';
    pauseBtn.disabled = !connected;
    pauseBtn.textContent = s === 'paused' ? 'Resume' : 'Pause';
    stopBtn.disabled = !(connected || s === 'connecting');
    stepBtn.disabled = s === 'playing' || s === 'connecting' || s === 'finished';
    if (text) status.textContent = text;
    else render();
  }

  function rate() {
    const r = Number(controls.elements.rate.value);
    return Math.min(MAX_SEND_HZ, (Number.isFinite(r) && r > 0 ? r : DEFAULT_RATE_HZ) * Number(controls.elements.speed.value));
  }

  function resetClock() {
    clock = { t0: performance.now(), sent: 0 };
  }

  function selectedCalibration() {
    return calibrations.find((c) => c.id === controls.elements.calibration.value);
  }

  /** Lists the calibrations (choosing `select`), then reads the chosen one for the card. */
  async function loadCalibrations(select, clearCard = true) {
    try {
      const [{ calibrations: list }, { base_persons: bps }] = await Promise.all([
        api('GET', '/v1/calibrations?limit=1000'),
        // Only for the names of fixed modes' base persons: without them, their ids.
        api('GET', '/v1/base-persons').catch(() => ({ base_persons: [] })),
      ]);
      calibrations = list;
      const names = new Map(bps.map((p) => [p.id, p.name]));
      fill(
        controls.elements.calibration,
        list.map((c) =>
          h('option', { value: c.id }, `${c.user} · ${num(c.hand_size_cm, 2)} cm · ${modeLabel(c.mode, names)} · ${c.raw_frames ? 'raw frames' : 'normalized'} · ${when(c.created_at)}`),
        ),
      );
      const wanted = select ?? calibrationArg;
      if (wanted && list.some((c) => c.id === wanted)) controls.elements.calibration.value = wanted;
      else {
        const normalized = list.find((c) => !c.raw_frames);
        if (normalized) controls.elements.calibration.value = normalized.id;
      }
      if (!list.length) say(msg, 'info', 'No calibration yet: choose a recording and calibrate from its fist.');
    } catch (err) {
      say(msg, 'error', `Could not load the calibrations: ${errorWords(err)}`);
    }
    if (clearCard) say(enrollMsg, 'info', '');
    await loadEnrollment();
  }

  async function loadBundled() {
    try {
      const { recordings } = await api('GET', '/admin/recordings');
      fill(
        controls.elements.bundled,
        h('option', { value: '' }, recordings.length ? '(choose one)' : '(none bundled)'),
        recordings.map((r) => h('option', { value: r.file }, r.name)),
      );
    } catch (err) {
      say(msg, 'error', `Could not list the bundled recordings: ${errorWords(err)}`);
    }
  }

  function useSource(json, name) {
    if (!Array.isArray(json) && !(json && typeof json.motions === 'object')) {
      throw new Error(`${name} is not a recording (name, hand_size_cm, fist, motions) nor a list of frames.`);
    }
    stop();
    source = json;
    sourceName = name;
    const motions = Array.isArray(json) ? [] : Object.keys(json.motions);
    fill(
      controls.elements.motion,
      h('option', { value: '' }, 'all motions, one after another'),
      motions.map((m) => h('option', { value: m }, `${motionLabel(m)} (${json.motions[m].length} trials)`)),
    );
    rebuildFrames();
    sentTrials = new Map();
    unanswered = null;
    say(enrollMsg, 'info', '');
    renderEnroll();
    fistBtn.disabled = !Array.isArray(json.fist);
    sourceInfo.textContent = Array.isArray(json)
      ? `${name}: ${json.length} frames, no true angles.`
      : `${name}: “${json.name}”, ${json.hand_size_cm} cm, ${motions.length} motions, normalized sensor values with true angles.`;
  }

  function rebuildFrames() {
    frames = source ? framesOf(source, controls.elements.motion.value) : [];
    if (frames.some((f) => !Array.isArray(f.s) || f.s.length !== 5)) {
      say(msg, 'error', `${sourceName}: some frames do not hold 5 sensor values.`);
      frames = [];
    }
    resetCounters();
    render();
  }

  async function fromFile(file) {
    try {
      controls.elements.bundled.value = '';
      useSource(await readJson(file), file.name);
      say(msg, 'info', '');
    } catch (err) {
      say(msg, 'error', err.message);
    }
  }

  controls.elements.bundled.addEventListener('change', async () => {
    const file = controls.elements.bundled.value;
    if (!file) return;
    say(msg, 'info', `Loading ${file}…`);
    try {
      useSource(await api('GET', path`/admin/recordings/${file}`), file);
      say(msg, 'info', '');
    } catch (err) {
      say(msg, 'error', `Could not load ${file}: ${errorWords(err)}`);
    }
  });
  controls.elements.motion.addEventListener('change', () => {
    stop();
    rebuildFrames();
  });
  controls.elements.speed.addEventListener('change', resetClock);
  controls.elements.rate.addEventListener('change', resetClock);
  controls.elements.view.addEventListener('change', render);

  fistBtn.addEventListener('click', async () => {
    if (!source?.fist) return;
    try {
      // The recording's values are normalized, so is this calibration: no normalization.
      const c = await api('POST', '/v1/calibrations', { user: `live ${source.name}`, fist: source.fist });
      await loadCalibrations(c.id);
      say(msg, 'ok', `Calibrated “${c.user}” from the recording’s fist: ${num(c.hand_size_cm, 2)} cm${c.extrapolated ? ' (extrapolated)' : ''}.`);
    } catch (err) {
      say(msg, 'error', `The server refused the calibration: ${errorWords(err)}`);
    }
  });

  /** The recording's trials of a motion, or none (a bare frame list has no motions). */
  function recordedTrials(motion) {
    const trials = !Array.isArray(source) ? source?.motions?.[motion] : null;
    return Array.isArray(trials) ? trials : [];
  }

  function sentOf(calId, motion) {
    return sentTrials.get(`${calId}\n${motion}`) ?? 0;
  }

  /** Per model motion with a trial left in the recording: the next one to send. */
  function trialsToSend(cal) {
    return Object.keys(cal.model?.motions ?? {}).flatMap((motion) => {
      const index = sentOf(cal.id, motion);
      const trial = recordedTrials(motion)[index];
      return trial ? [{ motion, index, frames: trial.map((f) => f.s) }] : [];
    });
  }

  function renderEnroll() {
    const cal = enrollCal;
    const motions = Object.keys(cal?.model?.motions ?? {});
    if (!cal) {
      enrollStatus.textContent = selectedCalibration() ? 'Loading the calibration…' : 'No calibration chosen.';
    } else {
      const held = motions.reduce((n, m) => n + heldTrials(cal, m), 0);
      enrollStatus.dataset.mode = modeName(cal.mode);
      enrollStatus.textContent =
        modeName(cal.mode) === 'enrolled'
          ? `“${cal.user}” is enrolled: ${held} of the user’s own trials in its model.`
          : `“${cal.user}” is not enrolled (mode ${modeName(cal.mode)}): its model is the base persons’ alone.`;
    }
    fill(
      enrollBody,
      motions.map((motion) => {
        const trials = recordedTrials(motion);
        const sent = sentOf(cal.id, motion);
        const held = heldTrials(cal, motion);
        let there;
        if (!source) there = 'no recording chosen';
        else if (!trials.length) there = 'no trial of it';
        else if (sent >= trials.length) there = `all ${trials.length} sent`;
        else there = `trial ${sent + 1} of ${trials.length} (${trials[sent].length} frames) to send`;
        return h(
          'tr',
          { dataset: { motion, held: String(held), recorded: String(trials.length), next: sent < trials.length ? String(sent + 1) : '' } },
          h('th', { scope: 'row' }, motionLabel(motion)),
          h('td', {}, motionInstruction(motion)),
          h('td', { class: 'num' }, String(held)),
          h('td', {}, there),
        );
      }),
    );
    const other = Array.isArray(source) ? [] : Object.keys(source?.motions ?? {}).filter((m) => !motions.includes(m));
    enrollOther.textContent = cal && other.length ? `Not a motion of this model, so not sent: ${other.map(motionLabel).join(', ')}.` : '';
    enrollBtn.disabled = enrolling || !cal || !source;
  }

  /** Reads the chosen calibration whole (its model's motions and enrolled trials). */
  async function loadEnrollment() {
    const cal = selectedCalibration();
    const load = (enrollLoads += 1);
    if (enrollCal?.id !== cal?.id) enrollCal = null;
    renderEnroll();
    if (!cal) return;
    try {
      const full = await api('GET', path`/v1/calibrations/${cal.id}`);
      if (load !== enrollLoads) return;
      enrollCal = full;
      renderEnroll();
    } catch (err) {
      if (load === enrollLoads) say(enrollMsg, 'error', `Could not load the calibration: ${errorWords(err)}`);
    }
  }

  async function enroll() {
    const cal = enrollCal;
    if (!cal || !source || enrolling) return;
    if (cal.normalization || selectedCalibration()?.raw_frames) {
      return say(enrollMsg, 'error', 'This calibration takes raw glove values; recordings hold normalized ones, so their trials cannot be enrolled into it. Choose a normalized calibration.');
    }
    const trials = trialsToSend(cal);
    if (!trials.length) {
      const motions = Object.keys(cal.model?.motions ?? {}).map(motionLabel).join(', ');
      const none = Object.keys(cal.model?.motions ?? {}).every((m) => !recordedTrials(m).length);
      return say(
        enrollMsg,
        'error',
        none
          ? `${sourceName} holds none of this model’s motions (${motions}): nothing was sent. Choose a recording with trials of them.`
          : `Every trial of ${sourceName} of this model’s motions has been enrolled into “${cal.user}” already: nothing was sent.`,
      );
    }
    const body = JSON.stringify({ trials: trials.map(({ motion, frames: f }) => ({ motion, frames: f })) });
    const url = path`/v1/calibrations/${cal.id}/enrollment`;
    // The same request again after an unanswered one keeps its key: enrolled once.
    const key = unanswered?.url === url && unanswered.body === body ? unanswered.key : crypto.randomUUID();
    unanswered = { url, body, key };
    enrolling = true;
    renderEnroll();
    say(enrollMsg, 'info', `Enrolling ${trials.length} trials…`);
    try {
      const answer = await api('POST', url, body, { headers: { 'Idempotency-Key': key } });
      unanswered = null;
      for (const t of trials) sentTrials.set(`${cal.id}\n${t.motion}`, t.index + 1);
      if (enrollCal?.id === cal.id) enrollCal = answer;
      const open = ws && selectedCalibration()?.id === cal.id;
      say(
        enrollMsg,
        'ok',
        `Enrolled ${trials.map((t) => `${motionLabel(t.motion)} (trial ${t.index + 1})`).join(', ')} into “${answer.user}”: its mode is now ${modeName(answer.mode)}. ` +
          (open
            ? 'The stream open now keeps the model it started with: press Start again to stream with the enrolled model and see its error.'
            : 'A stream started from now on uses the enrolled model (a stream already open keeps its own): press Start to see its error.'),
      );
      await loadCalibrations(selectedCalibration()?.id, false);
    } catch (err) {
      if (!retryable(err)) {
        unanswered = null;
        // The server names the request's trial by its index: say which of the recording's it is.
        const named = /trial (\d+)/.exec(err.detail ?? '');
        const t = named ? trials[Number(named[1])] : null;
        const which = t ? ` (request trial ${named[1]} is ${sourceName}’s ${motionLabel(t.motion)} trial ${t.index + 1})` : '';
        say(enrollMsg, 'error', `The server refused the enrollment: ${errorWords(err)}${which}. Nothing was enrolled.`);
      } else {
        say(enrollMsg, 'error', `The enrollment did not go through: ${errorWords(err)}. Clicking again sends the same request with the same Idempotency-Key, which the server enrolls once.`);
      }
    } finally {
      enrolling = false;
      renderEnroll();
    }
  }

  enrollBtn.addEventListener('click', enroll);
  controls.elements.calibration.addEventListener('change', () => {
    say(enrollMsg, 'info', '');
    loadEnrollment();
  });

  function resetCounters() {
    pending = [];
    inForce = null;
    next = 0;
    answered = 0;
    errSum = 0;
    errCount = 0;
    errorFrames = 0;
    last = null;
  }

  /** Opens a session; paused, it sends nothing until asked, or one frame with step. */
  async function start(paused = false, step = false) {
    stop();
    stepWhenOpen = step;
    const cal = selectedCalibration();
    if (!cal) return say(msg, 'error', 'Choose a calibration first.');
    if (!frames.length) return say(msg, 'error', 'Choose a recording with frames first.');
    if (cal.raw_frames) {
      return say(msg, 'error', 'This calibration takes raw glove values; recordings hold normalized ones. Choose a normalized calibration, or calibrate from the recording’s fist.');
    }
    say(msg, 'info', '');
    resetCounters();
    handView.forget();
    setState('connecting', 'Opening a session…');
    let socket;
    try {
      socket = await openStream(cal.id);
    } catch (err) {
      setState('idle', 'Not streaming.');
      return say(msg, 'error', `The server refused the session: ${errorWords(err)}`);
    }
    ws = socket;
    let opened = false;
    socket.addEventListener('open', () => {
      if (ws !== socket) return;
      opened = true;
      sendConfig(true);
      resetClock();
      setState(paused ? 'paused' : 'playing');
      if (stepWhenOpen) {
        stepWhenOpen = false;
        sendNext();
      }
      if (!paused) pump();
    });
    socket.addEventListener('message', (ev) => ws === socket && onAnswer(JSON.parse(ev.data)));
    socket.addEventListener('close', (ev) => {
      if (ws !== socket) return;
      ws = null;
      clearTimeout(timer);
      if (state === 'finished') return render();
      setState('closed');
      if (!opened) {
        // The browser hides the refusal's answer; the usual cause is the Origin check.
        return say(
          msg,
          'error',
          `The server refused the stream before it opened (close code ${ev.code}). If its log says the origin is not allowed, start it with --allowed-origins ${location.origin}.`,
        );
      }
      const why = ev.code === 1006 ? ' without a close frame: the connection dropped' : ev.reason ? `: ${ev.reason}` : '';
      say(msg, ev.code === 1000 ? 'info' : 'error', `The session closed with code ${ev.code}${why}.`);
    });
  }

  function sendNext() {
    if (!ws || ws.readyState !== WebSocket.OPEN || next >= frames.length) return false;
    ws.send(JSON.stringify({ seq: next, s: frames[next].s }));
    pending.push(next);
    next += 1;
    return true;
  }

  /** Sends the frames that are due at the chosen rate, then waits for the next one. */
  function pump() {
    timer = null;
    if (state !== 'playing') return;
    const due = Math.floor(((performance.now() - clock.t0) / 1000) * rate()) - clock.sent;
    for (let n = 0; n < Math.min(due, MAX_BURST) && next - answered < MAX_IN_FLIGHT; n += 1) {
      if (!sendNext()) break;
      clock.sent += 1;
    }
    if (due > MAX_BURST * 4) resetClock(); // fell far behind (a hidden tab): do not race to catch up
    if (next < frames.length) timer = setTimeout(pump, Math.max(2, 500 / rate()));
  }

  function onAnswer(m) {
    if (pending.shift() === 'config') return onConfigAnswer(m);
    answered += 1;
    if (m.type === 'error') {
      errorFrames += 1;
      say(msg, 'error', `Frame ${m.seq ?? '?'} refused: ${m.detail} (${m.code})`);
    } else {
      drawJoints(m);
      const f = frames[m.seq];
      if (f?.angles) {
        const e = absError(m.angles, f.angles);
        errSum += e;
        errCount += 15;
        last = { ...m, truth: f.angles, frameError: e / 15, frame: f };
      } else {
        last = { ...m, truth: null, frame: f };
      }
    }
    if (answered >= frames.length) {
      setState('finished', '');
      ws?.close(1000, 'recording done');
    }
    if (frameRequest === null) frameRequest = requestAnimationFrame(render);
  }

  /** Draws an answer's joints, of the hand in force when the server answered it. */
  function drawJoints(m) {
    const layout = inForce?.output.find((o) => o in LAYOUTS);
    if (!layout) return;
    try {
      handView.set(layout, m[layout], inForce.hand, m.clamped);
      showTurn();
    } catch (err) {
      handView.clear('The joints of this answer cannot be drawn.');
      say(msg, 'error', `Frame ${m.seq}: ${err.message}.`);
    }
  }

  function stop() {
    clearTimeout(timer);
    timer = null;
    stepWhenOpen = false;
    if (ws) {
      const socket = ws;
      ws = null;
      socket.close(1000, 'stopped');
      setState('idle', `Stopped after ${answered} of ${frames.length} frames.`);
    }
  }

  for (const input of [...viewControls.elements.hand, viewControls.elements.layout, controls.elements.estimator]) input.addEventListener('change', () => sendConfig());
  resetBtn.addEventListener('click', () => handView.reset());
  startBtn.addEventListener('click', () => start(false));
  stopBtn.addEventListener('click', stop);
  pauseBtn.addEventListener('click', () => {
    if (state === 'playing') {
      clearTimeout(timer);
      setState('paused');
    } else if (state === 'paused') {
      resetClock();
      setState('playing');
      pump();
    }
  });
  stepBtn.addEventListener('click', () => {
    if (state === 'paused') sendNext();
    else if (!ws) {
      start(true, true);
    }
  });

  function render() {
    frameRequest = null;
    const view = VIEWS[controls.elements.view.value] ?? VIEWS.palm;
    const estimate = last?.angles ?? FINGER_NAMES.map(() => [0, 0, 0]);
    // Room for the usual poses, grown to every hand drawn in this view so far: a pose
    // beyond them widens the picture (and keeps it so) rather than losing a fingertip.
    let box = union(extent(view), bounds(estimate, view));
    if (last?.truth) box = union(box, bounds(last.truth, view));
    if (fitted.view === view) box = union(box, fitted.box);
    fitted = { view, box };
    const w = box.x1 - box.x0;
    const gap = 2;
    // Half a finger's stroke and the joints' dots, with some air; below, a line for the
    // labels.
    const margin = 1;
    const labelLine = 1.2;
    picture.setAttribute(
      'viewBox',
      `${num(box.x0 - margin, 3)} ${num(box.y0 - margin, 3)} ${num(2 * w + gap + 2 * margin, 3)} ${num(box.y1 - box.y0 + 2 * margin + labelLine, 3)}`,
    );
    const labelY = box.y1 + margin + 0.8;
    fill(
      picture,
      drawHand(estimate, view, last ? 'est' : 'est idle', 0),
      last?.truth ? drawHand(last.truth, view, 'truth', w + gap) : null,
      svg('text', { x: box.x0 + w / 2, y: labelY, 'text-anchor': 'middle', class: 'label' }, 'estimate'),
      last?.truth ? svg('text', { x: box.x0 + w * 1.5 + gap, y: labelY, 'text-anchor': 'middle', class: 'label' }, 'true') : null,
    );

    const where = last?.frame?.motion ? ` · ${motionLabel(last.frame.motion)}, trial ${last.frame.trial}` : '';
    if (state !== 'connecting') {
      const words = { idle: 'Not streaming', playing: 'Streaming', paused: 'Paused', finished: 'Finished', closed: 'Closed' }[state];
      status.textContent = `${words} · frame ${answered} of ${frames.length} answered${where}${errorFrames ? ` · ${errorFrames} refused` : ''}`;
    }
    status.dataset.answered = String(answered);
    if (errCount) {
      const mean = errSum / errCount;
      errorText.dataset.error = String(mean);
      errorText.dataset.frames = String(errCount / 15);
      fill(
        errorText,
        h('strong', {}, `${mean.toFixed(3)}°`),
        ` mean absolute error over ${errCount / 15} frames × 15 joints`,
        last?.frameError !== undefined ? ` · this frame ${last.frameError.toFixed(2)}°` : '',
      );
    } else {
      delete errorText.dataset.error;
      fill(errorText, last && !last.truth ? 'This source has no true angles: no error to show.' : '');
    }

    fill(
      ratios,
      Object.entries(last?.ratios ?? {}).map(([name, r]) => {
        const bar = h('span', { class: 'bar' });
        bar.style.width = `${Math.max(0, Math.min(1, r)) * 100}%`;
        return h('div', { class: 'ratio', dataset: { motion: name } }, h('span', { class: 'name' }, motionLabel(name)), h('span', { class: 'track' }, bar), h('span', { class: 'value' }, r.toFixed(3)));
      }),
    );
    const clamped = last?.clamped ?? [];
    const wasClamped = (f, j) => clamped.some(([cf, cj]) => cf === f && cj === j);
    fill(
      anglesBody,
      last
        ? FINGER_NAMES.map((f, i) =>
            h(
              'tr',
              {},
              h('th', { scope: 'row' }, f),
              last.angles[i].map((a, j) =>
                wasClamped(i, j)
                  ? h('td', { class: 'num clamped', title: `${jointName([i, j])}: clamped into its anatomical range` }, `${a.toFixed(2)} ●`)
                  : h('td', { class: 'num' }, a.toFixed(2)),
              ),
              (last.truth?.[i] ?? [null, null, null]).map((a) => h('td', { class: 'num' }, a === null ? '—' : a.toFixed(2))),
            ),
          )
        : [],
    );
    clampedText.dataset.clamped = JSON.stringify(clamped);
    fill(
      clampedText,
      clamped.length
        ? [h('strong', {}, 'Clamped in this frame: '), clamped.map(jointName).join(', '), ' (into their anatomical range; the angles shown are the clamped ones).']
        : last
          ? 'No angle clamped in this frame.'
          : '',
    );
  }

  loadBundled();
  loadCalibrations();
  setState('idle', 'Not streaming.');
  render();
  showTurn();
  return () => {
    stop();
    handView.dispose();
    if (frameRequest !== null) cancelAnimationFrame(frameRequest);
  };
}
