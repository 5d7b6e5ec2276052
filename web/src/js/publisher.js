// The publisher: the microphone (getUserMedia -> AudioWorklet, or ScriptProcessor where there
// is none) resampled to 16 kHz mono s16le and sent as binary publish-audio messages; plus
// "say this text" (the server speaks it). Protocol: docs/protocol.md.
//
// Page state for tests: window.facecast (see `state`). URL parameters: room, token, lang,
// connect=1 (connect at once).
import { Chunker, Resampler } from './resampler.js';
import { MSG_PUBLISH_AUDIO, SUBPROTOCOL, makeBinary, roomUrl } from './protocol.js';

const OUT_RATE = 16000;
const CHUNK = 1600;  // 100 ms per message

const params = new URLSearchParams(location.search);
const room = params.get('room') || 'demo';

const state = {
  role: 'publish',
  room,
  connected: false,    // the server said hello
  micRunning: false,
  sentMessages: 0,
  sentSamples: 0,      // 16 kHz samples sent
  saysSent: 0,
  level: 0,
  inputRate: null,
  hello: null,
  status: 'starting',
  error: null,
};
window.facecast = state;

const $ = (id) => document.getElementById(id);
const ui = {
  status: $('status'), stats: $('stats'), room: $('room-name'), token: $('token'), lang: $('lang'),
  settings: $('settings'), connect: $('connect'), micStart: $('mic-start'), micStop: $('mic-stop'),
  level: $('level'), micInfo: $('mic-info'), sayForm: $('say-form'), sayText: $('say-text'), say: $('say'),
  viewerLink: $('viewer-link'),
};
ui.room.textContent = room;
ui.token.value = params.get('token') || '';
if (params.get('lang')) ui.lang.value = params.get('lang');
ui.viewerLink.href = `viewer.html?room=${encodeURIComponent(room)}`;

function setStatus(text, error = null) {
  state.status = text;
  if (error) state.error = error;
  ui.status.textContent = text;
  ui.status.className = error ? 'status bad' : state.connected ? 'status good' : 'status';
}

function showState() {
  ui.micStart.disabled = !state.connected || state.micRunning;
  ui.micStop.disabled = !state.micRunning;
  ui.say.disabled = !state.connected;
  ui.level.value = Math.min(1, state.level * 4);
  ui.stats.textContent = `sent ${(state.sentSamples / OUT_RATE).toFixed(1)} s of audio in ${state.sentMessages} messages` +
    (state.saysSent ? ` · ${state.saysSent} texts` : '');
}

let ws = null;

function send(data) {
  if (!ws || ws.readyState !== WebSocket.OPEN) return false;
  ws.send(data);
  return true;
}

function connect() {
  if (ws) ws.close(1000);
  let url;
  try {
    url = roomUrl(room, 'publish', { token: ui.token.value });
  } catch (e) {
    setStatus(e.message, e.message);
    return;
  }
  setStatus('connecting…');
  const socket = new WebSocket(url, SUBPROTOCOL);
  ws = socket;
  socket.binaryType = 'arraybuffer';
  socket.onopen = () => {
    socket.send(JSON.stringify({ type: 'start', audio: 'pcm_s16le', sample_rate: OUT_RATE, channels: 1, lang: ui.lang.value }));
  };
  socket.onmessage = (e) => {
    if (typeof e.data !== 'string') return;
    let m;
    try {
      m = JSON.parse(e.data);
    } catch {
      return;
    }
    if (m.type === 'hello') {
      state.hello = m;
      state.connected = true;
      state.error = null;
      setStatus(`live in room ${room}` + (m.latency_ms !== undefined ? ` (latency ${m.latency_ms} ms)` : ''));
    } else if (m.type === 'error') {
      setStatus(`server: ${m.reason}`, m.reason);
    }
    showState();
  };
  socket.onclose = (e) => {
    if (ws !== socket) return;
    state.connected = false;
    stopMic(false);
    const reasons = { 4403: 'bad token', 4409: 'the room has a publisher', 4503: 'the cluster is unavailable: try again', 1008: 'refused' };
    const why = e.reason || reasons[e.code] || '';
    setStatus(`disconnected (${e.code}${why ? ': ' + why : ''})`, e.code === 1000 ? null : `closed ${e.code} ${why}`);
    showState();
  };
  socket.onerror = () => setStatus('connection failed (is the token right?)', 'connection failed');
}

// ---------------------------------------------------------------------------------------------
// The microphone

let mic = null;  // {stream, ctx, node, source, sink}

function onPcm(pcm, level) {
  state.level = level;
  if (send(makeBinary(MSG_PUBLISH_AUDIO, 0, 0, new Uint8Array(pcm.buffer, pcm.byteOffset, pcm.byteLength)))) {
    state.sentMessages++;
    state.sentSamples += pcm.length;
  }
  showState();
}

// Set from the click to the end of startMic(): a second click while the first waits for the
// microphone or the worklet would open a second microphone.
let micStarting = false;

async function startMic() {
  if (mic || micStarting) return;
  micStarting = true;
  try {
    await openMic();
  } finally {
    // require-atomic-updates takes this for a write from a stale read; it is the flag's own end.
    // eslint-disable-next-line require-atomic-updates
    micStarting = false;
  }
}

async function openMic() {
  if (!navigator.mediaDevices || !navigator.mediaDevices.getUserMedia) {
    setStatus('no microphone access here (the page needs https or localhost)', 'no getUserMedia');
    return;
  }
  let stream;
  try {
    stream = await navigator.mediaDevices.getUserMedia({
      audio: { channelCount: 1, echoCancellation: false, noiseSuppression: false, autoGainControl: false },
    });
  } catch (e) {
    setStatus(`microphone: ${e.message || e.name}`, String(e.message || e.name));
    return;
  }
  const ctx = new AudioContext({ latencyHint: 'interactive' });
  if (ctx.state === 'suspended') await ctx.resume().catch(() => {});
  const source = ctx.createMediaStreamSource(stream);
  const sink = ctx.createGain();  // keeps the graph pulled; silent
  sink.gain.value = 0;
  sink.connect(ctx.destination);
  let node;
  if (ctx.audioWorklet) {
    await ctx.audioWorklet.addModule(new URL('./pcm_capture_worklet.js', import.meta.url));
    node = new AudioWorkletNode(ctx, 'pcm-capture', { processorOptions: { outRate: OUT_RATE, chunk: CHUNK }, channelCount: 1, channelCountMode: 'explicit' });
    node.port.onmessage = (e) => onPcm(e.data.pcm, e.data.level);
  } else {
    // no AudioWorklet (an old browser or an insecure page): the deprecated ScriptProcessor
    const resampler = new Resampler(ctx.sampleRate, OUT_RATE);
    const chunker = new Chunker(CHUNK);
    node = ctx.createScriptProcessor(4096, 1, 1);
    node.onaudioprocess = (e) => chunker.push(resampler.process(e.inputBuffer.getChannelData(0)), onPcm);
    node.flush = () => chunker.flush(onPcm);
  }
  source.connect(node);
  node.connect(sink);
  mic = { stream, ctx, node, source, sink };
  state.micRunning = true;
  state.inputRate = ctx.sampleRate;
  ui.micInfo.textContent = `${ctx.sampleRate} Hz → ${OUT_RATE} Hz`;
  setStatus(`live in room ${room}: speaking`);
  showState();
}

function stopMic(sendStop = true) {
  if (mic) {
    const m = mic;
    mic = null;
    if (m.node.port) m.node.port.postMessage('flush');
    else if (m.node.flush) m.node.flush();
    for (const t of m.stream.getTracks()) t.stop();
    // give the worklet a moment to post its last partial chunk
    setTimeout(() => {
      m.source.disconnect();
      m.node.disconnect();
      m.ctx.close().catch(() => {});
      if (sendStop) send(JSON.stringify({ type: 'stop' }));
    }, 150);
  } else if (sendStop) {
    send(JSON.stringify({ type: 'stop' }));
  }
  state.micRunning = false;
  state.level = 0;
  if (state.connected) setStatus(`live in room ${room}`);
  showState();
}

ui.settings.addEventListener('submit', (e) => {
  e.preventDefault();
  connect();
});
ui.micStart.addEventListener('click', () => startMic().catch((e) => setStatus(`microphone: ${e.message}`, e.message)));
ui.micStop.addEventListener('click', () => stopMic(true));
ui.sayForm.addEventListener('submit', (e) => {
  e.preventDefault();
  const text = ui.sayText.value.trim();
  if (!text) return;
  if (send(JSON.stringify({ type: 'say', text, lang: ui.lang.value }))) state.saysSent++;
  showState();
});

showState();
setStatus('not connected');
if (params.get('connect') === '1' || ui.token.value) connect();
