// The MRoCS dashboard: one page, no dependencies. It reads the daemon's live
// stream (/v1/live: status, events and the follower's pictures, as Server-Sent
// Events) with fetch, so that the API's bearer token can go with every
// request, and acts through the same API as the CLI. Everything shown is set as text, never
// as HTML: names and events come from configs and drones.
'use strict';

const $ = (id) => document.getElementById(id);
const TRAIL = 300;
const LATENCIES = 1000;

const ui = {
  token: takeToken(),
  status: null,
  positions: { estimated: [], truth: [] },
  trails: new Map(),
  lastSample: new Map(),
  verdict: null,
};

// What a test (or a curious operator) can read from the console.
window.mrocs = {
  statuses: 0,
  events: 0,
  eye: { frames: 0, camera: 0, recogniser: 0, latencies: [] },
};

/// The token: from `#token=...` once (then dropped from the address bar), or
/// from this tab's storage.
function takeToken() {
  const m = location.hash.match(/token=([^&]+)/);
  if (m) {
    const token = decodeURIComponent(m[1]);
    sessionStorage.setItem('mrocs-token', token);
    history.replaceState(null, '', location.pathname);
    return token;
  }
  return sessionStorage.getItem('mrocs-token');
}

function headers(extra) {
  const h = Object.assign({}, extra);
  if (ui.token) h.Authorization = 'Bearer ' + ui.token;
  return h;
}

async function api(path, options = {}) {
  const response = await fetch(path, Object.assign({}, options, { headers: headers(options.headers) }));
  if (response.status === 401) {
    $('token-form').hidden = false;
  }
  return response;
}

const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));

/// Reads `path` as a stream for as long as the page lives, reconnecting after
/// a pause when it ends or fails.
async function follow(path, onBytes) {
  for (;;) {
    try {
      const response = await api(path);
      if (response.ok) {
        const reader = response.body.getReader();
        for (;;) {
          const { value, done } = await reader.read();
          if (done) break;
          onBytes(value);
        }
      }
    } catch (e) {
      // The daemon went away or the link dropped: shown, then retried.
    }
    setLink(false);
    await sleep(1000);
  }
}

function setLink(up) {
  const badge = $('link');
  badge.textContent = up ? 'live' : 'offline';
  badge.className = 'badge ' + (up ? 'up' : 'lost');
}

// ---- /v1/live: Server-Sent Events over fetch --------------------------------

function sseReader(onEvent) {
  const decoder = new TextDecoder();
  let buffer = '';
  return (bytes) => {
    buffer += decoder.decode(bytes, { stream: true });
    let end;
    while ((end = buffer.indexOf('\n\n')) >= 0) {
      const block = buffer.slice(0, end);
      buffer = buffer.slice(end + 2);
      let name = 'message';
      const data = [];
      for (const line of block.split('\n')) {
        if (line.startsWith('event: ')) name = line.slice(7);
        else if (line.startsWith('data: ')) data.push(line.slice(6));
      }
      onEvent(name, data.join('\n'));
    }
  };
}

function onLive(name, data) {
  if (name === 'status') {
    const { status, positions, now_ms: now } = JSON.parse(data);
    window.mrocs.statuses += 1;
    setLink(true);
    ui.status = status;
    ui.positions = positions;
    showStatus(status, now);
    drawMap(status.geofence);
  } else if (name === 'log') {
    window.mrocs.events += 1;
    showEvent(JSON.parse(data));
  } else if (name === 'eye') {
    showEye(JSON.parse(data));
  } else if (name === 'lagged') {
    showEvent({ event: 'dashboard', why: data + ' events lost (the page fell behind)' });
  }
}

// ---- fleet ------------------------------------------------------------------

function fixed(v, digits, unit) {
  return v === null || v === undefined ? '–' : v.toFixed(digits) + unit;
}

function droneCard(name) {
  let card = document.querySelector(`.drone[data-name="${CSS.escape(name)}"]`);
  if (card) return card;
  card = document.createElement('div');
  card.className = 'drone';
  card.dataset.name = name;
  const title = document.createElement('div');
  title.className = 'name';
  const list = document.createElement('dl');
  for (const key of ['link', 'battery', 'state', 'altitude', 'attitude', 'velocity', 'navdata']) {
    const dt = document.createElement('dt');
    dt.textContent = key;
    const dd = document.createElement('dd');
    dd.dataset.key = key;
    list.append(dt, dd);
  }
  const horizon = document.createElement('canvas');
  horizon.width = 84;
  horizon.height = 84;
  horizon.className = 'horizon';
  card.append(title, list, horizon);
  $('fleet').append(card);
  return card;
}

function showStatus(status, now) {
  $('summary').textContent = status.summary;
  for (const d of status.drones) {
    const card = droneCard(d.name);
    card.querySelector('.name').textContent = `${d.name} (${d.role}, ${d.address})`;
    const set = (key, text) => { card.querySelector(`dd[data-key="${key}"]`).textContent = text; };
    set('link', d.link + (d.error ? ` (${d.error})` : ''));
    set('battery', fixed(d.battery_percent, 0, ' %'));
    set('state', (d.flight_state || '–') + (d.emergency ? ' EMERGENCY' : ''));
    set('altitude', fixed(d.altitude_m, 2, ' m'));
    const a = d.attitude_deg;
    set('attitude', a ? `roll ${a[0].toFixed(1)}° pitch ${a[1].toFixed(1)}° yaw ${a[2].toFixed(0)}°` : '–');
    const v = d.velocity_mps;
    set('velocity', v ? `${Math.hypot(v[0], v[1]).toFixed(2)} m/s (vz ${v[2].toFixed(2)})` : '–');
    set('navdata', navdataRate(d, now));
    drawHorizon(card.querySelector('canvas'), a);
  }
  showMission(status);
}

/// Packets a second and lost ones, from two samples a second or more apart.
function navdataRate(d, now) {
  const last = ui.lastSample.get(d.name);
  if (!last || now - last.now >= 1000) {
    if (last && d.navdata_sequence !== null && last.sequence !== null) {
      const seconds = (now - last.now) / 1000;
      const accepted = d.navdata_accepted - last.accepted;
      const lost = Math.max(0, d.navdata_sequence - last.sequence - accepted);
      ui.lastSample.set(d.name, { now, sequence: d.navdata_sequence, accepted: d.navdata_accepted,
        text: `${(accepted / seconds).toFixed(0)} Hz, ${lost} lost, ${d.link_losses} link losses` });
    } else {
      ui.lastSample.set(d.name, { now, sequence: d.navdata_sequence, accepted: d.navdata_accepted, text: '–' });
    }
  }
  return ui.lastSample.get(d.name).text;
}

function drawHorizon(canvas, attitude) {
  const g = canvas.getContext('2d');
  const r = canvas.width / 2;
  g.save();
  g.clearRect(0, 0, canvas.width, canvas.height);
  g.beginPath();
  g.arc(r, r, r - 1, 0, 2 * Math.PI);
  g.clip();
  const [roll, pitch] = attitude ? attitude : [0, 0];
  g.translate(r, r);
  g.rotate(-roll * Math.PI / 180);
  const shift = Math.max(-r, Math.min(r, pitch * 2));
  g.fillStyle = '#3a6ea5';
  g.fillRect(-2 * r, -2 * r, 4 * r, 2 * r + shift);
  g.fillStyle = '#7a5a34';
  g.fillRect(-2 * r, shift, 4 * r, 2 * r);
  g.restore();
  g.strokeStyle = '#f0b429';
  g.lineWidth = 2;
  g.beginPath();
  g.moveTo(r - 24, r); g.lineTo(r - 8, r); g.moveTo(r + 8, r); g.lineTo(r + 24, r);
  g.stroke();
}

// ---- map --------------------------------------------------------------------

function drawMap(geofence) {
  const canvas = $('map');
  const g = canvas.getContext('2d');
  for (const [name, p] of ui.positions.estimated) {
    const trail = ui.trails.get(name) || [];
    const last = trail[trail.length - 1];
    if (!last || Math.hypot(last[0] - p[0], last[1] - p[1]) > 0.02) trail.push(p);
    if (trail.length > TRAIL) trail.shift();
    ui.trails.set(name, trail);
  }
  // The view fits the drones and their trails (10 m across at least); the
  // geofence is drawn where it falls in it.
  const all = ui.positions.estimated.concat(ui.positions.truth).map(([, p]) => p);
  for (const trail of ui.trails.values()) all.push(...trail);
  if (!all.length) all.push([0, 0, 0], [5, 0, 0]);
  let [minX, maxX, minY, maxY] = [Infinity, -Infinity, Infinity, -Infinity];
  for (const p of all) {
    minX = Math.min(minX, p[0]); maxX = Math.max(maxX, p[0]);
    minY = Math.min(minY, p[1]); maxY = Math.max(maxY, p[1]);
  }
  const span = Math.max(10, maxX - minX + 2, maxY - minY + 2);
  const [midX, midY] = [(minX + maxX) / 2, (minY + maxY) / 2];
  const scale = Math.min(canvas.width, canvas.height) / span;
  // North (x) up, east (y) right.
  const at = (p) => [canvas.width / 2 + (p[1] - midY) * scale, canvas.height / 2 - (p[0] - midX) * scale];
  g.clearRect(0, 0, canvas.width, canvas.height);
  g.strokeStyle = '#2e343e';
  g.lineWidth = 1;
  const step = span > 40 ? 10 : span > 20 ? 5 : 1;
  for (let m = Math.ceil((midX - span) / step) * step; m <= midX + span; m += step) {
    const [, y] = at([m, 0]);
    g.beginPath(); g.moveTo(0, y); g.lineTo(canvas.width, y); g.stroke();
  }
  for (let m = Math.ceil((midY - span) / step) * step; m <= midY + span; m += step) {
    const [x] = at([0, m]);
    g.beginPath(); g.moveTo(x, 0); g.lineTo(x, canvas.height); g.stroke();
  }
  g.fillStyle = '#8a93a3';
  g.font = '11px system-ui';
  g.fillText(`grid ${step} m`, 6, canvas.height - 6);
  if (geofence) {
    const [x0, y0] = at([geofence.max[0], geofence.min[1]]);
    const [x1, y1] = at([geofence.min[0], geofence.max[1]]);
    g.setLineDash([4, 4]);
    g.strokeStyle = '#f0b429';
    g.strokeRect(x0, y0, x1 - x0, y1 - y0);
    g.setLineDash([]);
  }
  g.lineWidth = 1.5;
  g.strokeStyle = 'rgba(89, 168, 255, 0.5)';
  for (const trail of ui.trails.values()) {
    g.beginPath();
    trail.forEach((p, i) => { const [x, y] = at(p); if (i) g.lineTo(x, y); else g.moveTo(x, y); });
    g.stroke();
  }
  g.font = '12px system-ui';
  for (const [name, p] of ui.positions.truth) {
    const [x, y] = at(p);
    g.strokeStyle = '#4cc38a';
    g.beginPath(); g.arc(x, y, 7, 0, 2 * Math.PI); g.stroke();
    g.fillStyle = '#4cc38a';
    g.fillText(name, x + 9, y + 12);
  }
  for (const [name, p] of ui.positions.estimated) {
    const [x, y] = at(p);
    g.fillStyle = '#59a8ff';
    g.beginPath(); g.arc(x, y, 4, 0, 2 * Math.PI); g.fill();
    g.fillText(`${name} ${p[2].toFixed(1)} m`, x + 7, y - 6);
  }
}

// ---- mission ----------------------------------------------------------------

function cell(row, text, klass) {
  const td = document.createElement('td');
  td.textContent = text === null || text === undefined ? '–' : String(text);
  if (klass) td.className = klass;
  row.append(td);
}

function showMission(status) {
  const select = $('missions');
  const names = status.missions.join('\n');
  if (select.dataset.names !== names) {
    select.dataset.names = names;
    select.replaceChildren(...status.missions.map((m) => new Option(m, m)));
  }
  $('start').disabled = status.mission_running;
  const mission = status.mission;
  const body = $('rounds').tBodies[0];
  if (!mission) {
    $('mission-line').textContent = 'no mission yet';
    body.replaceChildren();
    return;
  }
  $('mission-line').textContent =
    `${mission.mission}: ${mission.state}, round ${Math.max(mission.round, 1)} of ${mission.rounds_planned}`;
  const rounds = mission.rounds.slice();
  if (mission.current) rounds.push(mission.current);
  body.replaceChildren(...rounds.map((r) => {
    const row = document.createElement('tr');
    cell(row, r.round);
    cell(row, r.sent);
    cell(row, r.recognized, r.correct === true ? 'yes' : r.correct === false ? 'no' : '');
    cell(row, r.confidence === null ? null : r.confidence.toFixed(2));
    cell(row, r.message);
    cell(row, r.forager_phase);
    cell(row, r.follower_phase);
    return row;
  }));
  const current = mission.current;
  $('eye-phase').textContent = current
    ? `round ${current.round}: forager ${current.forager_phase}, follower ${current.follower_phase}`
    : `mission ${mission.state}`;
  showVerdict(current);
}

/// The running verdict (the recogniser's latest while watching), or the
/// round's conclusion once there is one.
function showVerdict(current) {
  const box = $('eye-verdict');
  if (current && current.recognized) {
    box.textContent = `recognised ${current.recognized} (${(current.confidence || 0).toFixed(2)})` +
      (current.message ? ` = ${current.message}` : '');
    box.dataset.verdict = current.recognized;
  } else if (ui.verdict) {
    box.textContent = `seeing ${ui.verdict.pattern} (${ui.verdict.confidence.toFixed(2)})` +
      (ui.verdict.reason ? `: ${ui.verdict.reason}` : '');
    box.dataset.verdict = '';
  } else {
    box.textContent = 'no verdict yet';
    box.dataset.verdict = '';
  }
}

const WARN = new Set(['abort', 'link', 'land_all', 'round_timeout', 'unconfirmed', 'round_failed', 'dashboard']);
const BAD = new Set(['emergency']);

function showEvent(e) {
  // The eye is the round's first follower's: so is the verdict beside it.
  if (e.event === 'verdict' && !e.follower) {
    ui.verdict = e;
    showVerdict(ui.status && ui.status.mission ? ui.status.mission.current : null);
  }
  if (e.event === 'round_start') ui.verdict = null;
  const { t, utc, event, ...rest } = e;
  const li = document.createElement('li');
  const shown = (v) => typeof v === 'number' && !Number.isInteger(v) ? v.toFixed(2)
    : typeof v === 'object' ? JSON.stringify(v) : v;
  const details = Object.entries(rest).filter(([, v]) => v !== null).map(([k, v]) => `${k}=${shown(v)}`);
  li.textContent = `${t === undefined ? '' : t.toFixed(1) + ' s '}${event} ${details.join(' ')}`;
  if (WARN.has(event)) li.className = 'warn';
  if (BAD.has(event)) li.className = 'bad';
  const list = $('events');
  list.prepend(li);
  while (list.children.length > 200) list.lastChild.remove();
  if (event === 'mission_end') loadRuns();
}

async function act(path, what) {
  $('answer').textContent = `${what}…`;
  try {
    const response = await api(path, {
      method: 'POST',
      headers: { 'Content-Type': 'application/json' },
      body: '{}',
    });
    const answer = await response.json();
    if (answer.drones) {
      $('answer').textContent = `${what}: ` + answer.drones
        .map((d) => `${d.drone} ${d.confirmed ? 'confirmed' : 'NOT CONFIRMED (' + d.why + ')'}`).join(', ');
    } else if (answer.error) {
      $('answer').textContent = `${what}: ${answer.error}`;
    } else {
      $('answer').textContent = `${what}: started ${answer.mission} (${answer.rounds} rounds)`;
    }
  } catch (e) {
    $('answer').textContent = `${what}: no answer (${e.message})`;
  }
}

function wireControls() {
  $('start').addEventListener('click', () => {
    const name = $('missions').value;
    if (name) act(`/v1/missions/${encodeURIComponent(name)}/start`, `start ${name}`);
  });
  $('land').addEventListener('click', () => act('/v1/land', 'land all'));
  let disarm = null;
  const confirm = $('confirm-emergency');
  $('emergency').addEventListener('click', () => {
    confirm.hidden = false;
    clearTimeout(disarm);
    disarm = setTimeout(() => { confirm.hidden = true; }, 5000);
  });
  $('emergency-no').addEventListener('click', () => { confirm.hidden = true; });
  $('emergency-yes').addEventListener('click', () => {
    confirm.hidden = true;
    act('/v1/emergency', 'emergency');
  });
  $('token-form').addEventListener('submit', (e) => {
    e.preventDefault();
    ui.token = $('token').value;
    sessionStorage.setItem('mrocs-token', ui.token);
    $('token-form').hidden = true;
    loadRuns();
  });
}

// ---- the follower's eye ----------------------------------------------------

/// Draws the newest picture; one decodes at a time, and a picture that arrives
/// meanwhile replaces the one waiting.
const showEye = (() => {
  let decoding = false;
  let pending = null;
  const canvas = $('eye');
  const g = canvas.getContext('2d');

  async function show(record) {
    decoding = true;
    try {
      const jpeg = Uint8Array.from(atob(record.jpeg), (c) => c.charCodeAt(0));
      const bitmap = await createImageBitmap(new Blob([jpeg], { type: 'image/jpeg' }));
      g.drawImage(bitmap, 0, 0, canvas.width, canvas.height);
      bitmap.close();
      requestAnimationFrame(() => {
        const shown = performance.timeOrigin + performance.now();
        const eye = window.mrocs.eye;
        eye.frames += 1;
        eye[record.source] += 1;
        eye.latencies.push(shown - record.decoded_at_ms);
        if (eye.latencies.length > LATENCIES) eye.latencies.shift();
        const sorted = eye.latencies.slice().sort((a, b) => a - b);
        const q = (f) => sorted[Math.min(sorted.length - 1, Math.floor(f * sorted.length))].toFixed(0);
        $('eye-stats').textContent =
          `${record.source}, picture ${record.index}; decoded to shown ${q(0.5)} ms (p50), ${q(0.99)} ms (p99)`;
      });
    } catch (e) {
      // A picture that does not decode is skipped; the next one replaces it.
    }
    decoding = false;
    if (pending) {
      const next = pending;
      pending = null;
      show(next);
    }
  }

  return (record) => {
    if (decoding) pending = record;
    else show(record);
  };
})();

// ---- past runs --------------------------------------------------------------

async function loadRuns() {
  let runs;
  try {
    const response = await api('/v1/runs');
    if (!response.ok) return;
    runs = await response.json();
  } catch (e) {
    return;
  }
  const body = $('runs').tBodies[0];
  body.replaceChildren(...runs.map((run) => {
    const row = document.createElement('tr');
    cell(row, run.name);
    cell(row, run.state);
    cell(row, `${run.correct}/${run.rounds}`);
    cell(row, run.started);
    row.addEventListener('click', () => showRun(run.name));
    return row;
  }));
}

async function blobUrl(path) {
  const response = await api(path);
  if (!response.ok) return null;
  return URL.createObjectURL(await response.blob());
}

async function showRun(name) {
  const box = $('run');
  box.replaceChildren();
  const base = `/v1/runs/${encodeURIComponent(name)}/`;
  const response = await api(base + 'summary.json');
  if (!response.ok) {
    box.textContent = `${name}: no summary`;
    return;
  }
  const summary = await response.json();
  const title = document.createElement('h2');
  title.textContent = `${summary.mission}: ${summary.state}, ${summary.started} to ${summary.finished || '…'}`;
  box.append(title);
  for (const r of summary.rounds) {
    const folder = String(r.dir).split('/').pop();
    const line = document.createElement('p');
    line.textContent = `round ${r.round}: sent ${r.sent}, recognised ${r.recognized || 'nothing'}` +
      (r.message ? ` = ${r.message}` : '') + (r.correct ? ' (right)' : ' (wrong)');
    box.append(line);
    for (const figure of ['fused.png', 'filled.png', 'track.png']) {
      const url = await blobUrl(base + `${folder}/${figure}`);
      if (url) {
        const img = document.createElement('img');
        img.src = url;
        img.alt = `${folder} ${figure}`;
        box.append(img);
      }
    }
    if (r.recording) {
      const play = document.createElement('button');
      play.textContent = `play round ${r.round}'s recording`;
      play.addEventListener('click', async () => {
        const url = await blobUrl(base + `${folder}/follower.mp4`);
        if (!url) return;
        const video = document.createElement('video');
        video.controls = true;
        video.src = url;
        play.replaceWith(video);
        video.play().catch(() => {});
      });
      box.append(play);
    }
  }
}

// ---- start ------------------------------------------------------------------

wireControls();
follow('/v1/live', sseReader(onLive));
loadRuns();
