// A stand-in for facecast-serve, for developing the pages without it: serves a web root and
// speaks the viewer side of docs/protocol.md, replaying an Ogg file made by facecast-encode
// (Opus + FBA) in real time into a room whenever its publisher sends audio or "say".
// It does not recognise anything: the face is the file's. Not used by the final tests.
//
//   node web/test/mock_server.mjs --port 8080 --web-root build/web --media speech.ogg [--publish-token T]
import fs from 'node:fs';
import http from 'node:http';
import path from 'node:path';
import { WebSocketServer } from 'ws';
import { readFacecastOgg } from './lib/ogg.mjs';
import { MSG_AUDIO, MSG_FACE, MSG_PUBLISH_AUDIO, SUBPROTOCOL, makeBinary, makeFacePayload, parseBinary } from '../src/js/protocol.js';

const MIME = {
  '.html': 'text/html; charset=utf-8', '.js': 'text/javascript; charset=utf-8', '.mjs': 'text/javascript; charset=utf-8',
  '.css': 'text/css; charset=utf-8', '.json': 'application/json', '.wasm': 'application/wasm',
  '.glb': 'model/gltf-binary', '.png': 'image/png', '.svg': 'image/svg+xml',
};

// interpolation: the hello's table (default: the one in the media's FBA header, if any).
export function startMockServer({ port = 0, webRoot, media, publishToken = 'secret', latencyMs = 180, interpolation = null, log = () => {} }) {
  const clip = readFacecastOgg(new Uint8Array(fs.readFileSync(media)));
  if (interpolation) clip.interpolation = interpolation;
  const root = path.resolve(webRoot);
  const rooms = new Map();  // name -> {viewers: Set, publisher, timers: []}
  const room = (name) => {
    if (!rooms.has(name)) rooms.set(name, { viewers: new Set(), publisher: null, timers: [], playing: false });
    return rooms.get(name);
  };
  const hello = (name, extra = {}) => JSON.stringify({
    type: 'hello', protocol: 1, room: name, fps: clip.fps,
    frame_rate: { rate: Math.round(clip.fps), sixteenths: 0, frequency_offset: false },
    audio: { codec: 'opus', sample_rate: 48000, channels: 1, pre_skip: clip.preSkip },
    latency_ms: latencyMs, server: 'facecast mock',
    ...(clip.interpolation.length ? { interpolation: clip.interpolation } : {}), ...extra,
  });
  const broadcast = (r, data) => {
    for (const v of r.viewers) if (v.readyState === 1) v.send(data);
  };

  function play(r) {
    if (r.playing) return;
    r.playing = true;
    const t0 = Date.now() + latencyMs;
    const items = [
      ...clip.audio.map((a) => ({ t: a.end, msg: makeBinary(MSG_AUDIO, 0, a.end, a.packet) })),
      ...clip.face.map((f) => ({ t: f.time, msg: makeBinary(MSG_FACE, f.intra ? 1 : 0, f.time, makeFacePayload(f.frame, f.bits, f.plane)) })),
    ].sort((a, b) => a.t - b.t);
    for (const it of items) r.timers.push(setTimeout(() => broadcast(r, it.msg), Math.max(0, t0 + (it.t * 1000) / 48000 - Date.now())));
    const end = (items.at(-1).t * 1000) / 48000 + latencyMs + 50;
    r.timers.push(setTimeout(() => (r.playing = false), end));
  }

  const server = http.createServer((req, res) => {
    const url = new URL(req.url, 'http://x');
    let p = decodeURIComponent(url.pathname);
    if (p === '/') p = '/index.html';
    if (/^\/room\/[A-Za-z0-9_-]{1,64}\/?$/.test(p)) p = '/viewer.html';
    const file = path.join(root, path.normalize(p));
    if (!file.startsWith(root) || !fs.existsSync(file) || fs.statSync(file).isDirectory()) {
      res.writeHead(404).end('not found');
      return;
    }
    res.writeHead(200, { 'content-type': MIME[path.extname(file)] || 'application/octet-stream', 'cache-control': 'no-store' });
    fs.createReadStream(file).pipe(res);
  });

  const wss = new WebSocketServer({ noServer: true, handleProtocols: (protocols) => (protocols.has(SUBPROTOCOL) ? SUBPROTOCOL : false) });
  server.on('upgrade', (req, socket, head) => {
    const url = new URL(req.url, 'http://x');
    const m = url.pathname.match(/^\/room\/([A-Za-z0-9_-]{1,64})$/);
    const role = url.searchParams.get('role');
    if (!m || (role !== 'view' && role !== 'publish')) return socket.end('HTTP/1.1 404 Not Found\r\n\r\n');
    if (role === 'publish' && url.searchParams.get('token') !== publishToken) return socket.end('HTTP/1.1 403 Forbidden\r\n\r\n');
    wss.handleUpgrade(req, socket, head, (ws) => {
      const name = m[1], r = room(name);
      log(`${role} joined ${name}`);
      if (role === 'view') {
        r.viewers.add(ws);
        ws.send(hello(name));
        if (r.publisher) ws.send(JSON.stringify({ type: 'publisher', state: 'live' }));
        ws.on('message', (data, binary) => {
          if (binary) ws.close(1008, 'viewers send no media');
        });
        ws.on('close', () => r.viewers.delete(ws));
        return;
      }
      if (r.publisher) return ws.close(4409, 'room has a publisher');
      r.publisher = ws;
      let started = false;
      ws.on('message', (data, binary) => {
        if (!binary) {
          const msg = JSON.parse(data.toString());
          if (msg.type === 'start') {
            started = true;
            ws.send(hello(name, { role: 'publish' }));
            broadcast(r, JSON.stringify({ type: 'publisher', state: 'live' }));
          } else if (msg.type === 'say') {
            log(`say "${msg.text}"`);
            play(r);
          }
          return;
        }
        const b = parseBinary(data);
        if (!started || b.type !== MSG_PUBLISH_AUDIO) return ws.close(1008, 'unexpected message');
        r.audioBytes = (r.audioBytes || 0) + b.payload.length;
        (r.received ||= []).push(Buffer.from(b.payload));
        let peak = 0;
        const pcm = new Int16Array(b.payload.buffer.slice(b.payload.byteOffset, b.payload.byteOffset + (b.payload.length & ~1)));
        for (const s of pcm) peak = Math.max(peak, Math.abs(s));
        if (peak > 3000) play(r);  // speech: replay the clip
      });
      ws.on('close', () => {
        r.publisher = null;
        broadcast(r, JSON.stringify({ type: 'publisher', state: 'gone' }));
      });
    });
  });

  return new Promise((resolve) => {
    server.listen(port, '127.0.0.1', () => {
      resolve({
        port: server.address().port,
        rooms,
        close: () => {
          for (const r of rooms.values()) r.timers.forEach(clearTimeout);
          wss.clients.forEach((c) => c.terminate());
          server.close();
        },
      });
    });
  });
}

if (import.meta.url === `file://${process.argv[1]}`) {
  const arg = (name, dflt) => {
    const i = process.argv.indexOf(`--${name}`);
    return i > 0 ? process.argv[i + 1] : dflt;
  };
  const s = await startMockServer({
    port: Number(arg('port', 8080)), webRoot: arg('web-root', 'build/web'), media: arg('media'),
    publishToken: arg('publish-token', 'secret'), log: console.log,
  });
  console.log(`mock server on http://127.0.0.1:${s.port}/`);
}
