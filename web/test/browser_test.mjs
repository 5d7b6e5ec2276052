// The web client end to end, in headless Chromium: facecast-serve serves build/web; a publisher
// page speaks a WAV file into a room through a fake microphone; a viewer page of the room must
// decode face frames and audio packets, and its mouth must open and close with the speech.
// Saves build/test-output/browser_viewer.png (the viewer while the mouth is open).
//
//   node web/test/browser_test.mjs [--keep] [--mock]
// --mock runs against web/test/mock_server.mjs instead of build/bin/facecast-serve (for
// developing the pages without the server). Environment: CHROMIUM (default /usr/bin/chromium),
// FACECAST_SERVE_ARGS (extra server arguments), FACECAST_WEB_DIR (default build/web). Ends
// within 90 s.
import { spawn, spawnSync } from 'node:child_process';
import fs from 'node:fs';
import net from 'node:net';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const HERE = path.dirname(fileURLToPath(import.meta.url));
const ROOT = path.resolve(HERE, '../..');
const BUILD = path.join(ROOT, 'build');
const WEB_ROOT = process.env.FACECAST_WEB_DIR || path.join(BUILD, 'web');
const OUT_DIR = path.join(BUILD, 'test-output');
const SERVE = path.join(BUILD, 'bin', 'facecast-serve');
const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';
const USE_MOCK = process.argv.includes('--mock');
const MOCK_TABLE = [[8, 4, 870], [10, 5, 922], [51, 4, 870], [52, 5, 870], [53, 6, 870], [55, 8, 870], [57, 10, 870], [59, 12, 870]];
const KEEP = process.argv.includes('--keep');
const DEADLINE_MS = 85_000;
const TOKEN = 'browser-test-token';
const ROOM = 'browsertest';
const SENTENCES = ['Hello there.', 'I am a talking head, and I open my mouth when I speak.', 'Thank you, goodbye.'];

const t0 = Date.now();
const elapsed = () => ((Date.now() - t0) / 1000).toFixed(1);
const log = (...a) => console.log(`[browser_test ${elapsed()}s]`, ...a);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

const cleanups = [];
const consoleLines = [];  // the pages' console, shown when something fails
async function cleanup() {
  while (cleanups.length) {
    try {
      await cleanups.pop()();
    } catch {
      /* best effort */
    }
  }
}
const watchdog = setTimeout(async () => {
  console.log(`[browser_test] timed out after ${DEADLINE_MS / 1000} s`);
  console.log('0 passed, 1 failed');
  await cleanup();
  process.exit(1);
}, DEADLINE_MS);

function freePort() {
  return new Promise((resolve, reject) => {
    const s = net.createServer();
    s.unref();
    s.on('error', reject);
    s.listen(0, '127.0.0.1', () => {
      const { port } = s.address();
      s.close(() => resolve(port));
    });
  });
}

function run(cmd, args) {
  const r = spawnSync(cmd, args, { encoding: 'utf8' });
  if (r.error) throw new Error(`${cmd}: ${r.error.message}`);
  if (r.status !== 0) throw new Error(`${cmd} ${args.join(' ')}: exit ${r.status}: ${(r.stderr || '').trim().split('\n').pop()}`);
  return r;
}

// Speech with pauses between the sentences, 48 kHz mono 16-bit (what Chromium's fake
// microphone reads best), beginning and ending with silence.
function makeSpeechWav(dir) {
  const parts = [];
  SENTENCES.forEach((s, i) => {
    const f = path.join(dir, `s${i}.wav`);
    run('espeak-ng', ['-v', 'en', '-s', '150', '-w', f, s]);
    parts.push(f);
  });
  const out = path.join(OUT_DIR, 'browser_speech.wav');
  const inputs = [];
  let filter = '';
  // 1 s of silence first, 0.8 s between sentences, 2 s at the end
  inputs.push('-f', 'lavfi', '-t', '1.0', '-i', 'anullsrc=r=48000:cl=mono');
  parts.forEach((p, i) => {
    inputs.push('-i', p);
    if (i < parts.length - 1) inputs.push('-f', 'lavfi', '-t', '0.8', '-i', 'anullsrc=r=48000:cl=mono');
  });
  inputs.push('-f', 'lavfi', '-t', '2.0', '-i', 'anullsrc=r=48000:cl=mono');
  const n = 1 + parts.length + (parts.length - 1) + 1;
  for (let i = 0; i < n; ++i) filter += `[${i}:a]aresample=48000,aformat=sample_fmts=s16:channel_layouts=mono[a${i}];`;
  for (let i = 0; i < n; ++i) filter += `[a${i}]`;
  filter += `concat=n=${n}:v=0:a=1[out]`;
  run('ffmpeg', ['-hide_banner', '-loglevel', 'error', '-y', ...inputs, '-filter_complex', filter, '-map', '[out]', '-ar', '48000', '-ac', '1', '-c:a', 'pcm_s16le', out]);
  const bytes = fs.statSync(out).size;
  return { file: out, seconds: (bytes - 44) / 96000 };
}

async function waitHttp(url, ms) {
  const end = Date.now() + ms;
  for (;;) {
    try {
      const r = await fetch(url);
      if (r.ok) return;
    } catch {
      /* not up yet */
    }
    if (Date.now() > end) throw new Error(`${url} did not answer within ${ms / 1000} s`);
    await sleep(100);
  }
}

async function startServer(port, tmp) {
  if (USE_MOCK) {
    const { startMockServer } = await import('./mock_server.mjs');
    const media = path.join(tmp, 'mock.ogg');
    run(path.join(BUILD, 'bin', 'facecast-encode'), ['--say', SENTENCES.join(' '), '--lang', 'en', '-o', media]);
    // a hello with an interpolation table (the dominance model's outer lips and FAPs 8, 10),
    // which the viewer's decoder must take
    const s = await startMockServer({ port, webRoot: WEB_ROOT, media, publishToken: TOKEN, interpolation: MOCK_TABLE });
    cleanups.push(() => s.close());
    return s;
  }
  if (!fs.existsSync(SERVE)) throw new Error(`${SERVE} is not built`);
  const extra = (process.env.FACECAST_SERVE_ARGS || '').split(/\s+/).filter(Boolean);
  const args = ['--port', String(port), '--bind', '127.0.0.1', '--web-root', WEB_ROOT, '--publish-token', TOKEN, ...extra];
  log(`starting ${path.relative(ROOT, SERVE)} ${args.join(' ')}`);
  const logFile = fs.openSync(path.join(OUT_DIR, 'browser_server.log'), 'w');
  const child = spawn(SERVE, args, { stdio: ['ignore', logFile, logFile] });
  let exited = null;
  child.on('exit', (code, sig) => (exited = `exit ${code ?? sig}`));
  cleanups.push(async () => {
    if (exited) return;
    child.kill('SIGTERM');  // the server this test started, by its own handle
    for (let i = 0; i < 30 && !exited; ++i) await sleep(100);
    if (!exited) child.kill('SIGKILL');
  });
  const end = Date.now() + 15000;
  for (;;) {
    if (exited) throw new Error(`facecast-serve ended (${exited}); see build/test-output/browser_server.log`);
    try {
      await waitHttp(`http://127.0.0.1:${port}/`, 200);
      return;
    } catch {
      if (Date.now() > end) throw new Error('facecast-serve did not answer within 15 s');
    }
  }
}

// 10 ms RMS envelope of 16-bit samples.
function envelope(s16, rate) {
  const hop = Math.round(rate / 100), out = [];
  for (let at = 0; at + hop <= s16.length; at += hop) {
    let e = 0;
    for (let i = at; i < at + hop; ++i) e += s16[i] * s16[i];
    out.push(Math.sqrt(e / hop));
  }
  return out;
}

// How well envelope b follows envelope a: for every second of a with speech in it, the best
// normalised correlation with b at a lag of 0..maxLag frames (the fake microphone's clock
// drifts by a percent or so, so one lag does not fit the whole file). The median and the lag.
function envelopeCorrelation(a, b, maxLag) {
  const corr = (a0, a1, lag) => {
    const n = a1 - a0;
    let ma = 0, mb = 0;
    for (let i = a0; i < a1; ++i) {
      ma += a[i];
      mb += b[i + lag] || 0;
    }
    ma /= n;
    mb /= n;
    let sab = 0, saa = 0, sbb = 0;
    for (let i = a0; i < a1; ++i) {
      const x = a[i] - ma, y = (b[i + lag] || 0) - mb;
      sab += x * y;
      saa += x * x;
      sbb += y * y;
    }
    return sab / Math.sqrt(saa * sbb || 1);
  };
  const peak = Math.max(...a), rs = [], lags = [];
  for (let w = 0; w + 100 <= a.length; w += 100) {
    if (Math.max(...a.slice(w, w + 100)) < 0.2 * peak) continue;  // no speech in this second
    let best = -1, bestLag = 0;
    for (let lag = 0; lag <= maxLag; ++lag) {
      const r = corr(w, w + 100, lag);
      if (r > best) [best, bestLag] = [r, lag];
    }
    rs.push(best);
    lags.push(bestLag * 10);
  }
  rs.sort((x, y) => x - y);
  return { r: rs.length ? rs[rs.length >> 1] : 0, windows: rs.length, lagMs: lags };
}

function wavSamples(file) {
  const b = fs.readFileSync(file);
  return new Int16Array(b.buffer.slice(b.byteOffset + 44, b.byteOffset + b.length - ((b.length - 44) % 2)));
}

function writeWav(file, s16, rate) {
  const h = Buffer.alloc(44);
  h.write('RIFF', 0);
  h.writeUInt32LE(36 + s16.byteLength, 4);
  h.write('WAVEfmt ', 8);
  h.writeUInt32LE(16, 16);
  h.writeUInt16LE(1, 20);
  h.writeUInt16LE(1, 22);
  h.writeUInt32LE(rate, 24);
  h.writeUInt32LE(rate * 2, 28);
  h.writeUInt16LE(2, 32);
  h.writeUInt16LE(16, 34);
  h.write('data', 36);
  h.writeUInt32LE(s16.byteLength, 40);
  fs.writeFileSync(file, Buffer.concat([h, Buffer.from(s16.buffer, s16.byteOffset, s16.byteLength)]));
}

// The lag (ms) at which the face's open_jaw best follows the loudness of the audio being heard,
// from the viewer's A/V trace (both on the room clock), and the correlation there. Positive:
// the face comes after the sound.
function avLag(trace, maxMs = 400) {
  const { face, audio } = trace;
  if (face.length < 50 || audio.length < 50) return null;
  const lo = Math.max(face[0][0], audio[0][0]), hi = Math.min(face.at(-1)[0], audio.at(-1)[0]);
  const step = 480;  // 10 ms
  const grid = (pts) => {
    const out = [];
    let k = 0;
    for (let t = lo; t <= hi; t += step) {
      while (k + 1 < pts.length && pts[k + 1][0] <= t) ++k;
      const [t0, v0] = pts[k], [t1, v1] = pts[Math.min(k + 1, pts.length - 1)];
      out.push(t1 > t0 ? v0 + ((v1 - v0) * (t - t0)) / (t1 - t0) : v0);
    }
    return out;
  };
  const f = grid(face), a = grid(audio);
  let best = { lagMs: 0, r: -1 };
  for (let lag = -maxMs / 10; lag <= maxMs / 10; ++lag) {
    let n = 0, sf = 0, sa = 0, sff = 0, saa = 0, sfa = 0;
    for (let i = 0; i < a.length; ++i) {
      const j = i + lag;
      if (j < 0 || j >= f.length) continue;
      n++;
      sf += f[j];
      sa += a[i];
      sff += f[j] * f[j];
      saa += a[i] * a[i];
      sfa += f[j] * a[i];
    }
    if (n < 100) continue;
    const r = (sfa - (sf * sa) / n) / Math.sqrt((sff - (sf * sf) / n) * (saa - (sa * sa) / n) || 1);
    if (r > best.r) best = { lagMs: lag * 10, r };
  }
  return best;
}

// Open-and-close cycles in a series of open_jaw values: crossings of a high and a low threshold.
function mouthCycles(history) {
  const max = Math.max(0, ...history);
  const high = max * 0.5, low = max * 0.15;
  let state = 'closed', opens = 0, closes = 0;
  for (const v of history) {
    if (state === 'closed' && v >= high) {
      state = 'open';
      opens++;
    } else if (state === 'open' && v <= low) {
      state = 'closed';
      closes++;
    }
  }
  return { max, opens, closes, closedSamples: history.filter((v) => v <= low).length, openSamples: history.filter((v) => v >= high).length };
}

async function main() {
  fs.mkdirSync(OUT_DIR, { recursive: true });
  for (const f of ['index.html', 'viewer.html', 'publisher.html', 'js/fba_decoder_wasm.js', 'head.glb'])
    if (!fs.existsSync(path.join(WEB_ROOT, f))) throw new Error(`build/web/${f} is missing: run web/build.sh`);
  const tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'facecast-browser-'));
  cleanups.push(() => fs.rmSync(tmp, { recursive: true, force: true }));
  const wav = makeSpeechWav(tmp);
  log(`speech: ${path.relative(ROOT, wav.file)} (${wav.seconds.toFixed(1)} s)`);

  const port = await freePort();
  const mock = await startServer(port, tmp);
  const base = `http://127.0.0.1:${port}`;
  log(`server up at ${base}${USE_MOCK ? ' (mock)' : ''}`);

  const context = await chromium.launchPersistentContext(path.join(tmp, 'profile'), {
    executablePath: CHROMIUM,
    headless: true,
    viewport: { width: 800, height: 600 },
    args: [
      '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
      '--disable-component-update', '--disable-sync',
      '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
      '--autoplay-policy=no-user-gesture-required',
      '--use-fake-ui-for-media-stream', '--use-fake-device-for-media-stream',
      `--use-file-for-fake-audio-capture=${wav.file}%noloop`,
    ],
  });
  cleanups.push(() => context.close());
  await context.grantPermissions(['microphone'], { origin: base });
  const watch = (page, who) => {
    page.on('console', (m) => consoleLines.push(`${who} ${m.type()}: ${m.text()}`));
    page.on('pageerror', (e) => consoleLines.push(`${who} pageerror: ${e.message}`));
  };

  const viewer = await context.newPage();
  watch(viewer, 'viewer');
  await viewer.goto(`${base}/viewer.html?room=${ROOM}&aa=0`);
  await viewer.waitForFunction(() => window.facecast && window.facecast.connected && (window.facecast.headLoaded || window.facecast.error), null, { timeout: 20000 });
  const v0 = await viewer.evaluate(() => ({ head: window.facecast.head, error: window.facecast.error, audio: window.facecast.audioRunning }));
  log('viewer connected:', JSON.stringify(v0));

  const publisher = await context.newPage();
  watch(publisher, 'publisher');
  await publisher.goto(`${base}/publisher.html?room=${ROOM}&token=${TOKEN}`);
  await publisher.waitForFunction(() => window.facecast && window.facecast.connected, null, { timeout: 10000 });
  await publisher.click('#mic-start');
  await publisher.waitForFunction(() => window.facecast.micRunning, null, { timeout: 10000 });
  log('publisher speaking through the fake microphone');

  // Follow the viewer while the speech plays; keep the screenshot of the widest open mouth.
  const shot = path.join(OUT_DIR, 'browser_viewer.png');
  let best = 0, shots = 0, shotJaw = 0;
  const fpsSeen = [];
  const latency = (await publisher.evaluate(() => (window.facecast.hello && window.facecast.hello.latency_ms) || 0)) / 1000;
  async function follow(done, maxMs, screenshots) {
    const start = Date.now();
    for (;;) {
      const s = await viewer.evaluate(() => ({ jaw: window.facecast.jawOpen, frames: window.facecast.framesDecoded, fps: window.facecast.renderFps, n: window.facecast.mouthOpenHistory.length }));
      fpsSeen.push(s.fps);
      if (screenshots && s.jaw > best * 1.1 && s.jaw > 20 && shots < 14) {
        // hold the face drawn now while the screenshot is taken
        const held = await viewer.evaluate(() => {
          window.facecast.freeze = true;
          return window.facecast.shownJaw;
        });
        if (held > best) {
          // One loop, nothing else writes best: not the race require-atomic-updates looks for.
          // eslint-disable-next-line require-atomic-updates
          best = held;
          shots++;
          await viewer.screenshot({ path: shot });
          shotJaw = held;
        }
        await viewer.evaluate(() => (window.facecast.freeze = false));
      }
      if (done(s, Date.now() - start) || Date.now() - start > maxMs || Date.now() - t0 > DEADLINE_MS - 15000) return s;
      await sleep(100);
    }
  }
  // the WAV, then the server's latency, the viewer's jitter buffer and a margin
  const speechMs = (wav.seconds + latency + 0.3 + 1.5) * 1000;
  // A second viewer joins halfway through the speech: it catches up from the session's intra
  // plane (the planes since, decoded and not shown) and then shows the room as it goes on.
  let late = null;
  const lateJoin = sleep(wav.seconds * 500).then(async () => {
    late = await context.newPage();
    watch(late, 'late viewer');
    await late.goto(`${base}/viewer.html?room=${ROOM}&aa=0`);
  });
  await follow((s, ms) => ms > speechMs, speechMs + 1000, true);
  await lateJoin;
  const lateView = await late.evaluate(() => ({ caughtUp: window.facecast.caughtUp, frames: window.facecast.framesDecoded, errors: window.facecast.decodeErrors }));
  log(`late viewer: ${lateView.caughtUp} planes caught up, ${lateView.frames} face frames shown, decoder errors ${lateView.errors}`);
  if (!shots) await viewer.screenshot({ path: shot });
  const pub = await publisher.evaluate(() => ({ ...window.facecast, hello: undefined }));
  const view = await viewer.evaluate(() => ({ ...window.facecast, hello: undefined, mouthOpenHistory: window.facecast.mouthOpenHistory.slice() }));
  const cycles = mouthCycles(view.mouthOpenHistory);
  await publisher.click('#mic-stop');
  log('microphone stopped; now "say this text"');

  // "say": the server speaks a text into the room
  await sleep(1000);
  const before = await viewer.evaluate(() => ({ frames: window.facecast.framesDecoded, n: window.facecast.mouthOpenHistory.length }));
  await publisher.fill('#say-text', 'Open your mouth wide and say ah.');
  await publisher.click('#say');
  let opened = false, closedSince = null;
  await follow((s) => {
    const jawMax = Math.max(cycles.max, 30);
    if (s.jaw >= 0.5 * jawMax) opened = true;
    if (opened && s.jaw <= 0.15 * jawMax) closedSince ??= Date.now();
    else closedSince = null;
    return opened && closedSince && Date.now() - closedSince > 1000;
  }, 15000, false);
  const afterSay = await viewer.evaluate(() => ({ frames: window.facecast.framesDecoded, history: window.facecast.mouthOpenHistory.slice() }));
  const sayCycles = mouthCycles(afterSay.history.slice(before.n));
  log(`say: ${afterSay.frames - before.frames} more face frames, max open_jaw ${sayCycles.max}, ${sayCycles.opens} openings`);

  log(`publisher: sent ${(pub.sentSamples / 16000).toFixed(1)} s in ${pub.sentMessages} messages (input ${pub.inputRate} Hz)`);
  log(`viewer: ${view.framesDecoded} face frames, ${view.audioPackets} audio packets (${view.audioDecoded} played, audio ${view.audioRunning ? 'running' : 'not running'}), ` +
    `decoder errors ${view.decodeErrors}, ${view.connects} connection(s), drawing ${Math.min(...fpsSeen)}-${Math.max(...fpsSeen)} frames/s`);
  log(`mouth: ${view.mouthOpenHistory.length} samples, max open_jaw ${cycles.max}, ${cycles.opens} openings, ${cycles.closes} closings`);
  log(`open_jaw history: ${view.mouthOpenHistory.join(' ')}`);
  const sync = avLag(view.avTrace);
  if (sync) log(`A/V: open_jaw follows the heard loudness best at ${sync.lagMs} ms (r = ${sync.r.toFixed(2)})`);
  fs.writeFileSync(path.join(OUT_DIR, 'browser_state.json'), JSON.stringify({ publisher: pub, viewer: view, cycles, say: { history: afterSay.history.slice(before.n), cycles: sayCycles }, console: consoleLines }, null, 1));

  const checks = [
    ['the publisher sent most of the speech', pub.sentSamples >= 0.6 * wav.seconds * 16000],
    ['the viewer decoded face frames (framesDecoded > 0)', view.framesDecoded > 0],
    ['the viewer received audio packets (audioPackets > 0)', view.audioPackets > 0],
    ['the viewer played audio (WebCodecs Opus + Web Audio)', view.audioDecoded > 0],
    ['no FBA decoder errors', view.decodeErrors === 0],
    ['the viewer stayed connected (one connection)', view.connects === 1],
    ['the mouth opened (open_jaw reached a clear maximum)', cycles.max >= 30 && cycles.openSamples >= 3],
    ['the mouth closed again between openings', cycles.closedSamples >= 5 && cycles.closes >= 2],
    ['open and closed phases alternate (>= 2 openings)', cycles.opens >= 2],
    ['the screenshot was saved', fs.existsSync(shot) && fs.statSync(shot).size > 1000],
    ['"say this text": more face frames came and the mouth opened', afterSay.frames - before.frames > 10 && sayCycles.opens >= 1 && sayCycles.max >= 30],
  ];
  // (the mock restarts its clip whenever it hears speech, so clips overlap and blur the
  // correlation: this is judged with the real server only)
  if (!mock) checks.push(['the face follows the audio heard (A/V lag within 120 ms, r >= 0.3)', !!sync && Math.abs(sync.lagMs) <= 120 && sync.r >= 0.3]);
  if (mock) checks.push(['the viewer\'s decoder took the hello\'s interpolation table', view.interpolation === MOCK_TABLE.length && !view.error]);
  // (the mock sends no catch-up planes)
  if (!mock) checks.push(['a viewer joining mid-speech caught up from the intra plane and showed the rest, no decoder error', lateView.caughtUp > 0 && lateView.frames > 10 && lateView.errors === 0]);
  if (mock) {
    // the mock keeps what the publisher sent: it must be the speech, at 16 kHz
    const r = mock.rooms.get(ROOM);
    const sent = r && r.received ? new Int16Array(Buffer.concat(r.received).buffer.slice(0)) : new Int16Array(0);
    writeWav(path.join(OUT_DIR, 'browser_published.wav'), sent, 16000);
    const c = envelopeCorrelation(envelope(wavSamples(wav.file), 48000), envelope(sent, 16000), 300);
    log(`published audio: ${(sent.length / 16000).toFixed(1)} s; envelope correlation with the WAV: median ${c.r.toFixed(3)} over ${c.windows} s of speech, lags ${c.lagMs.join(' ')} ms`);
    checks.push(['the published PCM (16 kHz s16le) is the speech of the WAV', c.windows >= 3 && c.r > 0.9]);
  }
  let passed = 0, failed = 0;
  for (const [what, ok] of checks) {
    console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}`);
    ok ? passed++ : failed++;
  }
  if (failed) for (const l of consoleLines.slice(-30)) console.log(`  | ${l}`);
  log(`screenshot: ${path.relative(ROOT, shot)} (open_jaw ${Math.round(shotJaw)})`);
  console.log(`${passed} passed, ${failed} failed`);
  return failed ? 1 : 0;
}

let code = 1;
try {
  code = await main();
} catch (e) {
  console.log(`[browser_test] error: ${e.message}`);
  for (const l of consoleLines.slice(-30)) console.log(`  | ${l}`);
  console.log('0 passed, 1 failed');
  code = 1;
}
clearTimeout(watchdog);
if (!KEEP) await cleanup();
else log('--keep: leaving the server and the browser running');
process.exit(code);
