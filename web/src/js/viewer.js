// The viewer: joins a room as role=view, decodes the FBA planes with the WebAssembly decoder
// and the Opus packets with WebCodecs, plays the audio and shows the face frame of the audio
// being heard on the head (three.js).
//
// Page state for tests and curious users: window.facecast (see `state` below).
import * as THREE from 'three';
import { FOV_Y_DEGREES, applyShading, frameHead, loadShading, makeBackground } from './face_shading.js';
import { loadHead } from './head_rig.js';
import { FbaDecoder, loadFbaModule } from './fba_decoder.js';
import { FaceTimeline, Playout } from './playout.js';
import {
  FLAG_CATCH_UP, FLAG_INTRA, MSG_AUDIO, MSG_FACE, PROTOCOL_VERSION, SUBPROTOCOL, parseBinary, parseFacePayload, roomUrl,
} from './protocol.js';

const params = new URLSearchParams(location.search);
const pathRoom = location.pathname.match(/\/room\/([A-Za-z0-9_-]{1,64})\/?$/);
const room = (pathRoom && pathRoom[1]) || params.get('room') || 'demo';
const token = params.get('token') || '';
const headUrl = params.get('head') || 'head.glb';
const jitter = Math.min(2, Math.max(0.05, Number(params.get('jitter') || 0.3)));

const HISTORY = 3000;

// What the page shows, for people and tests.
const state = {
  room,
  connected: false,        // the socket is open and the server said hello
  publisher: 'unknown',    // "live" | "gone" | "unknown"
  framesDecoded: 0,        // face frames the wasm decoder gave (to show)
  caughtUp: 0,             // planes from before we joined, decoded to reach the room, not shown
  facePackets: 0,
  audioPackets: 0,
  audioDecoded: 0,         // Opus packets decoded and scheduled
  audioRunning: false,
  clock: null,             // the room clock time being shown (48 kHz samples)
  jawOpen: 0,              // open_jaw (FAP 3) of the face shown, FAPU
  mouthOpenHistory: [],    // open_jaw of the shown face, sampled 25 times a second while media play
  avTrace: { face: [], audio: [] },  // [clock, open_jaw] shown and [clock, RMS] heard, 25 a second
  decodeErrors: 0,
  interpolation: 0,        // entries of the hello's interpolation table the decoder applies
  skipped: 0,
  headLoaded: false,
  renderFps: 0,            // frames drawn per second
  shownJaw: 0,             // open_jaw of the face drawn last
  freeze: false,           // true: keep drawing the face drawn last (screenshots)
  connects: 0,             // WebSocket connections made (more than 1: it reconnected)
  head: null,
  status: 'starting',
  error: null,
  hello: null,
};
window.facecast = state;

const $ = (id) => document.getElementById(id);
const ui = {
  status: $('status'),
  stats: $('stats'),
  room: $('room-name'),
  audio: $('audio-start'),
  stage: $('stage'),
};
ui.room.textContent = room;
document.title = `facecast: ${room}`;

function setStatus(text, error = null) {
  state.status = text;
  if (error) state.error = error;
  ui.status.textContent = text;
  ui.status.className = error ? 'status bad' : state.connected ? 'status good' : 'status';
}

function showStats() {
  const s = state;
  if (s.freeze) return;
  ui.stats.textContent =
    `face frames ${s.framesDecoded} · audio packets ${s.audioPackets} (played ${s.audioDecoded})` +
    ` · open_jaw ${Math.round(s.jawOpen)}` +
    (s.clock !== null ? ` · clock ${(s.clock / 48000).toFixed(2)} s` : '') +
    (playout.stats.rebased ? ` · resynced ${playout.stats.rebased}×` : '') +
    (s.skipped ? ` · skipped ${s.skipped}×` : '') +
    (s.decodeErrors ? ` · decoder errors ${s.decodeErrors}` : '');
  ui.audio.hidden = state.audioRunning || !playout.audioSupported;
}

// ---------------------------------------------------------------------------------------------
// Rendering

// ?aa=0 turns antialiasing off (software GL, slow machines)
const renderer = new THREE.WebGLRenderer({ antialias: params.get('aa') !== '0', preserveDrawingBuffer: true });
renderer.setPixelRatio(Math.min(2, window.devicePixelRatio || 1));
renderer.outputColorSpace = THREE.SRGBColorSpace;
ui.stage.appendChild(renderer.domElement);
const scene = new THREE.Scene();
// The native player's shading, background and framing (face_shading.js): no three.js lights.
scene.add(makeBackground());
const camera = new THREE.PerspectiveCamera(FOV_Y_DEGREES, 1, 0.01, 10);

function resize() {
  const w = ui.stage.clientWidth || 640, h = ui.stage.clientHeight || 480;
  renderer.setSize(w, h, false);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
}
window.addEventListener('resize', resize);
resize();

let rig = null;

function frameCamera() {
  frameHead(camera, rig, camera.aspect);
}
window.addEventListener('resize', () => rig && frameCamera());

// ---------------------------------------------------------------------------------------------
// Media

const playout = new Playout({ jitter, onStatus: () => (state.audioRunning = playout.audioRunning) });
const timeline = new FaceTimeline();
let wasm = null;
let decoder = null;
let waitIntra = true;  // a new decoder starts at an intra plane
let ws = null;
let lastHistoryClock = -Infinity;
const rest = new Float32Array(69);
const shown = new Float32Array(69);

// A new decoder that derives what the room's stream leaves out (the hello's "interpolation");
// a table the decoder refuses is reported and the face shown without it.
function resetDecoder() {
  if (decoder) decoder.destroy();
  decoder = wasm ? new FbaDecoder(wasm, { expectStartCode: false }) : null;
  const table = state.hello && state.hello.interpolation;
  state.interpolation = 0;
  if (decoder && table) {
    try {
      decoder.setInterpolation(table);
      state.interpolation = table.length;
    } catch (e) {
      state.error = `the room's interpolation table: ${e.message || e}`;
      console.warn('facecast:', state.error);
      decoder.destroy();
      decoder = new FbaDecoder(wasm, { expectStartCode: false });
    }
  }
  waitIntra = true;
}

function newEpoch() {
  playout.stopAudio();
  playout.newEpoch();
  timeline.clear();
  resetDecoder();
  lastHistoryClock = -Infinity;
  state.avTrace = { face: [], audio: [] };  // one clock per trace
}

function onFace(msg) {
  state.facePackets++;
  let face;
  try {
    face = parseFacePayload(msg.payload);
  } catch (e) {
    console.warn('facecast:', e.message);
    return;
  }
  const { bits, plane } = face;
  const intra = (msg.flags & FLAG_INTRA) !== 0;
  if (!decoder) return;
  if (waitIntra && !intra) return;  // a decoder starts at an intra plane
  waitIntra = false;
  // A plane from before we joined brings the decoder to where the room is; its time has passed.
  const catchUp = (msg.flags & FLAG_CATCH_UP) !== 0;
  if (catchUp) state.caughtUp++;
  else playout.ensureBase(msg.timestamp);
  try {
    decoder.pushPlane(plane, bits);
    for (let f = decoder.next(); f; f = decoder.next()) {
      if (catchUp) continue;
      state.framesDecoded++;
      const values = rig ? rig.resolve(f) : Float32Array.from(f.values);
      timeline.add(msg.timestamp, values);
    }
  } catch (e) {
    state.decodeErrors++;
    state.error = String(e.message || e);
    console.warn('facecast: FBA decoder:', state.error);
    resetDecoder();
    send({ type: 'request_intra' });
  }
}

function onText(text) {
  let m;
  try {
    m = JSON.parse(text);
  } catch {
    return;
  }
  switch (m.type) {
    case 'hello':
      state.hello = m;
      state.connected = true;
      resetDecoder();  // with the room's interpolation table
      if (m.protocol !== PROTOCOL_VERSION) console.warn(`facecast: server speaks protocol ${m.protocol}`);
      setStatus(`connected to room ${room}` + (m.server ? ` (${m.server})` : ''));
      break;
    case 'publisher':
      state.publisher = m.state;
      if (m.state === 'live') {
        newEpoch();
        setStatus(`room ${room}: live`);
      } else if (m.state === 'gone') {
        // the media already queued still play; then the face is at rest
        timeline.endTime = timeline.length ? timeline.times[timeline.length - 1] + 4000 : 0;
        setStatus(`room ${room}: the publisher left`);
      }
      break;
    case 'skipped':
      state.skipped++;
      newEpoch();
      break;
    case 'error':
      setStatus(`server: ${m.reason}`, m.reason);
      break;
    default:
      break;  // later protocol versions: ignore what is not known
  }
}

function onBinary(data) {
  let msg;
  try {
    msg = parseBinary(data);
  } catch (e) {
    console.warn('facecast:', e.message);
    return;
  }
  if (msg.type === MSG_AUDIO) {
    state.audioPackets++;
    playout.pushAudio(msg.timestamp, msg.payload);
  } else if (msg.type === MSG_FACE) {
    onFace(msg);
  } else if (msg.type < 16) {
    // an unknown media type would change the media: the protocol says close (a page may only
    // close with 1000 or 3000-4999)
    setStatus(`closed: the server sent media of an unknown type ${msg.type}`, `unknown media type ${msg.type}`);
    closedForGood = true;
    ws.close(1000, `unknown media message type ${msg.type}`);
  }
}

function send(obj) {
  if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(obj));
}

let retry = 0;
let closedForGood = false;
function connect() {
  let url;
  try {
    url = roomUrl(room, 'view', { token });
  } catch (e) {
    setStatus(e.message, e.message);
    return;
  }
  setStatus(`connecting to ${room}…`);
  ws = new WebSocket(url, SUBPROTOCOL);
  ws.binaryType = 'arraybuffer';
  ws.onopen = () => {
    retry = 0;
    state.connects++;
    newEpoch();
  };
  ws.onmessage = (e) => (typeof e.data === 'string' ? onText(e.data) : onBinary(e.data));
  ws.onclose = (e) => {
    state.connected = false;
    const why = e.reason ? `: ${e.reason}` : '';
    if (closedForGood) return;
    if (e.code === 4403 || e.code === 1008 || e.code === 1009) {
      setStatus(`closed (${e.code}${why})`, `closed ${e.code}${why}`);
      return;  // retrying would not help
    }
    const wait = Math.min(10, 0.5 * 2 ** retry++);
    setStatus(`disconnected (${e.code}${why}); retrying in ${wait} s`);
    setTimeout(connect, wait * 1000);
  };
}

// ---------------------------------------------------------------------------------------------
// The frame loop: the face of the audio being heard.

// The face of the audio being heard, at the clock time now.
function currentValues() {
  const clock = playout.position();
  state.clock = clock;
  if (clock === null) return rest;
  return timeline.sample(clock, shown) || rest;
}

// 25 times a second, whatever the drawing rate: the page state and its histories.
function sampleState() {
  const values = currentValues();
  state.jawOpen = values[3];
  state.audioRunning = playout.audioRunning;
  state.audioDecoded = playout.stats.scheduled;
  const clock = state.clock;
  if (clock !== null && timeline.length && clock - lastHistoryClock >= 1440) {  // 30 ms: every 40 ms tick
    lastHistoryClock = clock;
    state.mouthOpenHistory.push(Math.round(values[3]));
    if (state.mouthOpenHistory.length > HISTORY) state.mouthOpenHistory.splice(0, HISTORY / 2);
    const t = state.avTrace, level = playout.audioLevel();
    t.face.push([Math.round(clock), Math.round(values[3])]);
    if (level) t.audio.push([Math.round(level.clock), Number(level.rms.toFixed(5))]);
    for (const k of ['face', 'audio']) if (t[k].length > HISTORY) t[k].splice(0, HISTORY / 2);
  }
  showStats();
}

// Drawing: as often as the browser draws.
let ticks = 0, tickWindow = performance.now();
function tick() {
  requestAnimationFrame(tick);
  ticks++;
  const now = performance.now();
  if (now - tickWindow >= 1000) {
    state.renderFps = Math.round((ticks * 1000) / (now - tickWindow));
    ticks = 0;
    tickWindow = now;
  }
  const values = currentValues();
  state.jawOpen = values[3];
  if (rig) {
    if (!state.freeze) {
      rig.apply(values);
      state.shownJaw = values[3];
    }
    renderer.render(scene, camera);
  }
}

ui.audio.addEventListener('click', async () => {
  await playout.startAudio();
  state.audioRunning = playout.audioRunning;
});

async function main() {
  setStatus('loading the decoder and the head…');
  const headPromise = Promise.all([loadHead(headUrl, { dracoPath: 'vendor/draco/' }), loadShading()]).then(
    ([r, shading]) => {
      applyShading(r, shading);
      rig = r;
      scene.add(rig.mesh);
      frameCamera();
      state.headLoaded = true;
      state.head = { name: r.name, vertices: r.vertexCount, parts: r.parts, fields: r.fields.length, rotations: r.rotations.length };
    },
    (e) => {
      state.error = `head: ${e.message || e}`;
      console.error('facecast: head', e);
    },
  );
  wasm = await loadFbaModule();
  resetDecoder();
  // Audio starts on its own where autoplay is allowed; elsewhere the button starts it.
  if (playout.audioSupported) await playout.startAudio();
  state.audioRunning = playout.audioRunning;
  await headPromise;
  if (!state.headLoaded) setStatus(`no head: ${state.error}`, state.error);
  connect();
  requestAnimationFrame(tick);
  setInterval(sampleState, 40);
}

main().catch((e) => {
  console.error(e);
  setStatus(`failed: ${e.message || e}`, String(e.message || e));
});
