// The tilf viewer: reads the service's own API (docs/api.md) and its event stream. No
// libraries; every element it fills is in index.html.
'use strict';

const $ = (id) => document.getElementById(id);

// ---- the API, with the token asked for once when the service wants one ----------------------

const api = {
  token: sessionStorage.getItem('tilf-token'),
  asking: null,

  async askToken() {
    if (!this.asking) {
      this.asking = new Promise((resolve) => {
        const dialog = $('token-dialog');
        dialog.addEventListener('close', () => {
          this.token = $('token').value.trim();
          sessionStorage.setItem('tilf-token', this.token);
          this.asking = null;
          resolve();
        }, { once: true });
        dialog.showModal();
      });
    }
    return this.asking;
  },

  async fetch(path, options = {}) {
    for (let attempt = 0; ; ++attempt) {
      const headers = new Headers(options.headers || {});
      if (this.token) headers.set('Authorization', 'Bearer ' + this.token);
      const res = await fetch(path, { ...options, headers });
      if (res.status !== 401 || attempt > 0) return res;
      await this.askToken();
    }
  },

  async json(path, options = {}) {
    const res = await this.fetch(path, options);
    const body = await res.json().catch(() => ({}));
    if (!res.ok) {
      const e = body.error || {};
      throw new Error(`${options.method || 'GET'} ${path}: ${res.status} ${e.code || ''}` +
                      `${e.field ? ' (' + e.field + ')' : ''}: ${e.message || res.statusText}`);
    }
    return body;
  },

  send(method, path, body) {
    return this.json(path, {
      method,
      headers: body === undefined ? {} : { 'Content-Type': 'application/json' },
      body: body === undefined ? undefined : JSON.stringify(body),
    });
  },
};

function showError(e) {
  $('error').textContent = e ? String(e.message || e) : '';
}

// ---- vectors -----------------------------------------------------------------------------

const add = (a, b) => a.map((v, i) => v + b[i]);
const sub = (a, b) => a.map((v, i) => v - b[i]);
const scale = (a, s) => a.map((v) => v * s);
const dot = (a, b) => a.reduce((s, v, i) => s + v * b[i], 0);
const norm = (a) => scale(a, 1 / Math.hypot(...a));
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
  a[0] * b[1] - a[1] * b[0]];
const fmt = (v) => v.map((x) => x.toFixed(3)).join(',');

// ---- state -------------------------------------------------------------------------------

const state = {
  scene: null,
  view: null,      // {camera, eye, target, fov, moved}
  events: [],      // the timeline's events, oldest first
  live: true,
  at: null,        // the event the scrubber stands on (null: the capture) when not live
  lights: [],
  stream: null,    // AbortController of the frame stream
  restartTimer: 0,
};

// ---- the frame: a progressive stream, restarted when the view or the time changes --------

// The t that selects an event's version: its time plus a microsecond, since a JSON number holds
// an epoch time in ns only to about 0.2 us (an event within 1 us after it is one at "the same" t).
const tOf = (event) => (event ? String(event.t_ns / 1e9 + 1e-6) : '0');

function frameQuery() {
  const v = state.view;
  const q = new URLSearchParams({
    camera: v.camera, width: '640', height: '360',
    spp: String(Math.max(1, Number($('spp').value) || 1)),
    exposure: String(Number($('exposure').value) || 0),
  });
  if (v.moved) {
    q.set('eye', fmt(v.eye));
    q.set('target', fmt(v.target));
    q.set('fov', String(v.fov));
  }
  if (!state.live) q.set('t', tOf(state.at));
  return q;
}

function indexOf(bytes, pattern, from) {
  outer: for (let i = from; i + pattern.length <= bytes.length; ++i) {
    for (let j = 0; j < pattern.length; ++j) if (bytes[i + j] !== pattern[j]) continue outer;
    return i;
  }
  return -1;
}

// Reads multipart/x-mixed-replace parts from a fetch body; calls onPart(headers, bytes).
async function readParts(res, onPart) {
  const reader = res.body.getReader();
  const crlf2 = [13, 10, 13, 10];
  let buf = new Uint8Array(0);
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return;
    const joined = new Uint8Array(buf.length + value.length);
    joined.set(buf);
    joined.set(value, buf.length);
    buf = joined;
    for (;;) {
      const end = indexOf(buf, crlf2, 0);
      if (end < 0) break;
      const head = new TextDecoder().decode(buf.subarray(0, end));
      const headers = {};
      for (const line of head.split('\r\n').slice(1)) {
        const colon = line.indexOf(':');
        if (colon > 0) headers[line.slice(0, colon).toLowerCase()] = line.slice(colon + 1).trim();
      }
      const length = Number(headers['content-length']);
      if (buf.length < end + 4 + length + 2) break;
      onPart(headers, buf.slice(end + 4, end + 4 + length));
      buf = buf.slice(end + 4 + length + 2);
    }
  }
}

async function streamFrame() {
  if (state.stream) state.stream.abort();
  const controller = new AbortController();
  state.stream = controller;
  const img = $('frame');
  try {
    const res = await api.fetch('/v1/frames/stream?' + frameQuery(), { signal: controller.signal });
    if (!res.ok) throw new Error('frame stream: ' + res.status + ' ' + (await res.text()));
    await readParts(res, (headers, bytes) => {
      if (controller.signal.aborted) return;
      const url = URL.createObjectURL(new Blob([bytes], { type: headers['content-type'] }));
      const old = img.src;
      img.src = url;
      if (old.startsWith('blob:')) URL.revokeObjectURL(old);
      img.dataset.version = headers['x-tilf-version'];
      img.dataset.samples = headers['x-tilf-samples'];
      const t = Number(headers['x-tilf-time']);
      $('frame-info').textContent = `version ${headers['x-tilf-version']} · ` +
        `${headers['x-tilf-samples']} spp · ` +
        (t > 0 ? new Date(t * 1000).toLocaleTimeString() : 'the capture');
    });
  } catch (e) {
    if (e.name !== 'AbortError') showError(e);
  }
}

// Restarts the stream soon (a drag moves the view many times a second).
function restartFrame() {
  clearTimeout(state.restartTimer);
  state.restartTimer = setTimeout(streamFrame, 60);
}

// ---- the camera: picked from the scene's, orbited and panned around the objects ----------

function pickCamera(name) {
  const v = state.scene.frames.views[name];
  state.view = { camera: name, eye: v.eye.slice(), target: v.target.slice(), fov: v.fov,
    moved: false };
  restartFrame();
}

function orbit(dx, dy) {
  const v = state.view;
  const centre = state.scene.frames.orbit_centre;
  const offset = sub(v.eye, centre);
  const r = Math.hypot(...offset);
  let azimuth = Math.atan2(offset[0], offset[2]) - dx * 0.01;
  let elevation = Math.asin(Math.max(-1, Math.min(1, offset[1] / r))) + dy * 0.01;
  elevation = Math.max(-1.45, Math.min(1.45, elevation));
  v.eye = add(centre, [r * Math.cos(elevation) * Math.sin(azimuth), r * Math.sin(elevation),
    r * Math.cos(elevation) * Math.cos(azimuth)]);
  v.target = centre.slice();
  v.moved = true;
}

function pan(dx, dy) {
  const v = state.view;
  const forward = norm(sub(v.target, v.eye));
  const right = norm(cross(forward, [0, 1, 0]));
  const up = cross(right, forward);
  const step = Math.hypot(...sub(v.target, v.eye)) * 0.002;
  const move = add(scale(right, -dx * step), scale(up, dy * step));
  v.eye = add(v.eye, move);
  v.target = add(v.target, move);
  v.moved = true;
}

function dolly(amount) {
  const v = state.view;
  const toward = sub(v.target, v.eye);
  const d = Math.hypot(...toward);
  const next = Math.max(0.05, d * Math.exp(amount));
  v.eye = sub(v.target, scale(norm(toward), next));
  v.moved = true;
}

function setUpCameraControls() {
  const box = $('frame-box');
  let drag = null;
  box.addEventListener('contextmenu', (e) => e.preventDefault());
  box.addEventListener('pointerdown', (e) => {
    drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 };
    box.setPointerCapture(e.pointerId);
  });
  box.addEventListener('pointermove', (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX;
    drag.y = e.clientY;
    (drag.pan ? pan : orbit)(dx, dy);
    restartFrame();
  });
  box.addEventListener('pointerup', () => { drag = null; });
  box.addEventListener('wheel', (e) => {
    e.preventDefault();
    dolly(Math.sign(e.deltaY) * 0.1);
    restartFrame();
  }, { passive: false });
  $('camera').addEventListener('change', (e) => pickCamera(e.target.value));
  $('reset-view').addEventListener('click', () => pickCamera(state.view.camera));
  $('spp').addEventListener('change', restartFrame);
  $('exposure').addEventListener('change', restartFrame);
}

// ---- the timeline: a scrubber over the stored events, live follow, the event stream --------

function describe(e) {
  const s = e.state || {};
  if (s.add) return `added ${s.add.id || ''}`;
  if (s.remove) return `removed ${s.remove}`;
  const ids = (s.lights || []).map((l) => l.id);
  return ids.length ? `changed ${ids.join(', ')}` : 'change';
}

function renderTimeline() {
  const scrub = $('scrub');
  scrub.max = String(state.events.length);
  if (state.live) scrub.value = scrub.max;
  const at = state.live ? state.events[state.events.length - 1] : state.at;
  $('scrub-label').textContent = state.live ? 'live' :
    at ? `event ${at.id} · ${new Date(at.t * 1000).toLocaleTimeString()}` : 'the capture';
  const list = $('events');
  list.replaceChildren(...state.events.slice(-50).reverse().map((e) => {
    const li = document.createElement('li');
    li.dataset.id = String(e.id);
    li.value = e.id;
    li.textContent = `${new Date(e.t * 1000).toLocaleTimeString()} ${e.source}: ${describe(e)}`;
    if (at && at.id === e.id) li.className = 'current';
    return li;
  }));
  list.dataset.count = String(state.events.length);
}

async function loadTimeline() {
  const health = await api.json('/v1/health');
  const after = Math.max(0, health.events - 5000);
  const body = await api.json(`/v1/timeline?after=${after}&limit=5000`);
  state.events = body.events;
  renderTimeline();
}

function setUpTimeline() {
  $('live').addEventListener('change', (e) => {
    state.live = e.target.checked;
    renderTimeline();
    restartFrame();
  });
  $('scrub').addEventListener('input', (e) => {
    const i = Number(e.target.value);
    state.live = i >= state.events.length;
    $('live').checked = state.live;
    state.at = state.live ? null : (i === 0 ? null : state.events[i - 1]);
    renderTimeline();
    restartFrame();
  });
  const source = new EventSource('/v1/timeline/stream');
  source.addEventListener('change', (m) => {
    const e = JSON.parse(m.data);
    if (state.events.length && state.events[state.events.length - 1].id >= e.id) return;
    state.events.push(e);
    renderTimeline();
    loadLights().catch(showError);
  });
  source.addEventListener('snapshot', (m) => {
    const s = JSON.parse(m.data);
    $('status').textContent = `applied version ${s.version}`;
  });
}

// ---- lights: on/off, intensity, colour, position, direction; add and remove ---------------

const hex = (c) => '#' + c.map((v) => Math.round(Math.max(0, Math.min(1, v)) * 255)
  .toString(16).padStart(2, '0')).join('');
const unhex = (h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16) / 255);

function numberInputs(values, step) {
  return values.map((v) => {
    const input = document.createElement('input');
    input.type = 'number';
    input.step = step;
    input.value = Number(v).toFixed(3);
    return input;
  });
}

function row(label, ...children) {
  const div = document.createElement('div');
  div.className = 'row';
  const span = document.createElement('span');
  span.textContent = label;
  div.append(span, ...children);
  return div;
}

function lightEditor(light) {
  const box = document.createElement('div');
  box.className = 'light';
  box.dataset.id = light.id;
  const name = document.createElement('span');
  name.className = 'name';
  name.textContent = light.id;
  const on = document.createElement('input');
  on.type = 'checkbox';
  on.checked = light.on !== false;
  on.className = 'on';
  const remove = document.createElement('button');
  remove.type = 'button';
  remove.textContent = 'remove';
  remove.className = 'remove';
  const intensity = numberInputs([light.intensity ?? 1], '0.1')[0];
  intensity.className = 'intensity';
  const color = document.createElement('input');
  color.type = 'color';
  color.value = hex(light.color || [1, 1, 1]);
  const position = numberInputs(light.position || [0, 0, 0], '0.05');
  position.forEach((p) => p.classList.add('position'));
  const direction = light.direction ? numberInputs(light.direction, '0.1') : [];
  const apply = document.createElement('button');
  apply.type = 'button';
  apply.textContent = 'apply';
  apply.className = 'apply';
  box.append(row('', name, on, remove), row('intensity', intensity, color),
    row('position', ...position));
  if (direction.length) box.append(row('direction', ...direction));
  box.append(apply);

  const post = (fields) => api.send('POST', '/v1/changes', { lights: [{ id: light.id, ...fields }] })
    .then(() => showError(null), showError);
  on.addEventListener('change', () => post({ on: on.checked }));
  apply.addEventListener('click', () => {
    const change = {
      intensity: Number(intensity.value), color: unhex(color.value),
      position: position.map((p) => Number(p.value)),
    };
    if (direction.length) change.direction = direction.map((d) => Number(d.value));
    post(change);
  });
  remove.addEventListener('click', () => api.send('DELETE', '/v1/lights/' +
    encodeURIComponent(light.id)).then(() => showError(null), showError));
  return box;
}

async function loadLights() {
  const body = await api.json('/v1/lights');
  state.lights = body.lights;
  $('lights').replaceChildren(...state.lights.map(lightEditor));
  drawTopView();
}

function setUpLights() {
  const c = state.scene.frames.orbit_centre;
  $('new-light').value = JSON.stringify({
    id: 'lamp-1', type: 'point',
    position: [c[0], c[1] + 0.8, c[2]].map((v) => Math.round(v * 1000) / 1000), intensity: [4, 4, 4],
    radius: 0.05,
  }, null, 1);
  $('add-light').addEventListener('click', async () => {
    try {
      await api.send('POST', '/v1/lights', JSON.parse($('new-light').value));
      showError(null);
    } catch (e) {
      showError(e);
    }
  });
}

// ---- tracking sessions -------------------------------------------------------------------

async function loadSessions() {
  const body = await api.json('/v1/sessions');
  $('sessions').replaceChildren(...body.sessions.map((s) => {
    const li = document.createElement('li');
    li.dataset.id = s.id;
    li.textContent = `${s.id} ${s.state}: ${s.frames} frames, ${s.changes} changes` +
      (s.error ? ` (${s.error})` : '');
    if (s.state === 'running') {
      const stop = document.createElement('button');
      stop.type = 'button';
      stop.textContent = 'stop';
      stop.addEventListener('click', () => api.send('DELETE', '/v1/sessions/' + s.id)
        .then(loadSessions, showError));
      li.append(' ', stop);
    }
    return li;
  }));
}

function setUpSessions() {
  $('start-session').addEventListener('click', async () => {
    try {
      const config = $('session-config').value.trim();
      await api.send('POST', '/v1/sessions', {
        source: $('session-source').value.trim(), config: config ? JSON.parse(config) : {},
      });
      showError(null);
      await loadSessions();
    } catch (e) {
      showError(e);
    }
  });
  setInterval(() => loadSessions().catch(showError), 2000);
}

// ---- the ILF slice at a point picked on a top view of the room ----------------------------

function topViewFrame() {
  const canvas = $('top-view');
  const room = state.scene.room_bounds;
  const w = room.max[0] - room.min[0], d = room.max[2] - room.min[2];
  const s = Math.min((canvas.width - 10) / w, (canvas.height - 10) / d);
  return {
    s,
    toCanvas: (x, z) => [5 + (x - room.min[0]) * s, 5 + (z - room.min[2]) * s],
    toRoom: (cx, cy) => [room.min[0] + (cx - 5) / s, room.min[2] + (cy - 5) / s],
  };
}

function drawTopView(picked) {
  const canvas = $('top-view');
  const g = canvas.getContext('2d');
  const f = topViewFrame();
  const room = state.scene.room_bounds, region = state.scene.ilf.region;
  g.clearRect(0, 0, canvas.width, canvas.height);
  g.strokeStyle = '#556';
  const [rx, rz] = f.toCanvas(room.min[0], room.min[2]);
  g.strokeRect(rx, rz, (room.max[0] - room.min[0]) * f.s, (room.max[2] - room.min[2]) * f.s);
  g.fillStyle = 'rgba(90, 140, 220, 0.35)';
  const [qx, qz] = f.toCanvas(region.min[0], region.min[2]);
  g.fillRect(qx, qz, (region.max[0] - region.min[0]) * f.s, (region.max[2] - region.min[2]) * f.s);
  g.fillStyle = '#ffd75e';
  for (const l of state.lights) {
    if (!l.position) continue;
    const [x, z] = f.toCanvas(l.position[0], l.position[2]);
    g.beginPath();
    g.arc(x, z, 4, 0, 2 * Math.PI);
    g.fill();
  }
  if (picked) {
    const [x, z] = f.toCanvas(picked[0], picked[2]);
    g.strokeStyle = '#f55';
    g.strokeRect(x - 4, z - 4, 8, 8);
  }
}

async function showSlice(at) {
  const q = new URLSearchParams({ at: fmt(at), res: '256x128' });
  if (!state.live) q.set('t', tOf(state.at));
  const res = await api.fetch('/v1/ilf/slice?' + q);
  if (!res.ok) throw new Error('slice: ' + res.status + ' ' + (await res.text()));
  const img = $('slice');
  const old = img.src;
  img.src = URL.createObjectURL(await res.blob());
  if (old.startsWith('blob:')) URL.revokeObjectURL(old);
  $('slice-info').textContent = `at ${fmt(at)} · version ${res.headers.get('X-Tilf-Version')}`;
}

function setUpSlice() {
  const region = state.scene.ilf.region;
  $('slice-y').value = ((region.min[1] + region.max[1]) / 2).toFixed(2);
  $('top-view').addEventListener('click', (e) => {
    const rect = e.target.getBoundingClientRect();
    const [x, z] = topViewFrame().toRoom(e.clientX - rect.left, e.clientY - rect.top);
    const clamp = (v, i) => Math.max(region.min[i], Math.min(region.max[i], v));
    const at = [clamp(x, 0), clamp(Number($('slice-y').value), 1), clamp(z, 2)];
    drawTopView(at);
    showSlice(at).then(() => showError(null), showError);
  });
}

// ---- start -------------------------------------------------------------------------------

async function start() {
  state.scene = await api.json('/v1/scene');
  $('room').textContent = state.scene.name;
  const cameras = state.scene.frames.cameras;
  $('camera').replaceChildren(...cameras.map((name) => new Option(name, name)));
  $('camera').value = state.scene.frames.default_camera;
  $('spp').max = String(state.scene.frames.max_spp);
  setUpCameraControls();
  setUpTimeline();
  setUpLights();
  setUpSessions();
  setUpSlice();
  await Promise.all([loadTimeline(), loadLights(), loadSessions()]);
  pickCamera(state.scene.frames.default_camera);
  $('status').textContent = 'ready';
  document.body.dataset.ready = 'true';
}

start().catch(showError);
