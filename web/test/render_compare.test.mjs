// The web viewer and the native player show the same face for the same frame: the native
// renderer (player/src/renderer.cpp, through tests/player/face_rig_golden.cpp --render, headless
// GL) draws the golden frames of the default head; headless Chromium (playwright-core, WebGL 2 on
// SwiftShader) draws the same frames with the viewer's rig and shading (head_rig.js,
// face_shading.js, build/web); the two pictures of each frame must agree within the tolerances
// below. A control checks that the comparison sees a change of the face: the native picture of
// one frame against the web picture of another must fail them.
//
//   node --test web/test/render_compare.test.mjs
// Environment: FACECAST_RIG_GOLDEN_TOOL, FACECAST_HEAD, FACECAST_WEB_DIR (default build/web),
// FACECAST_TEST_OUTPUT (where the pictures go: render_compare/), CHROMIUM (default
// /usr/bin/chromium).
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { after, before, test } from 'node:test';
import { chromium } from 'playwright-core';
import { BUILD, HEAD, TEST_OUTPUT, runRigGolden } from './lib/rig_golden.mjs';

const WEB_ROOT = process.env.FACECAST_WEB_DIR || path.join(BUILD, 'web');
const OUT_DIR = path.join(TEST_OUTPUT, 'render_compare');
const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';
const WIDTH = 512, HEIGHT = 512;
const ORIGIN = 'http://facecast.test';

// Measured 2026-12-22 (default head, 512x512, 4x multisampling on both sides, llvmpipe against
// SwiftShader): mean 0.059-0.064/255, 0.09-0.10% of the pixels far (edge pixels where the two
// rasterisers' samples fall differently, up to 105/255 on a few). The three.js lights and glTF
// materials the viewer had before: mean 17.4/255, 34% far. The key light 7 degrees off on one
// side: mean 3.0; 4% dimmer: mean 1.15. Another face (the control): mean 5.0, 5.9% far.
// The ICT head (ctest facecast_web_render_compare_ict): mean 0.037-0.044/255, 0.03-0.04% far.
const MEAN_TOLERANCE = 0.5;   // mean absolute difference over all pixels and channels, of 255
const FAR_LEVEL = 24;         // a pixel is "far" if a channel differs by more than this
const FAR_TOLERANCE = 0.004;  // the share of far pixels allowed

const PAGE = `<!doctype html><html><head><meta charset="utf-8">
<script type="importmap">{ "imports": {
  "three": "/web/vendor/three/three.module.js", "three/addons/": "/web/vendor/three/addons/" } }</script>
<script type="module">
import * as THREE from 'three';
import { loadHead } from '/web/js/head_rig.js';
import { applyShading, frameHead, loadShading, makeBackground } from '/web/js/face_shading.js';
const W = ${WIDTH}, H = ${HEIGHT};
try {
  const [rig, shading] = await Promise.all([loadHead('/head.glb', { dracoPath: '/web/vendor/draco/' }), loadShading()]);
  applyShading(rig, shading);
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setSize(W, H, false);
  renderer.outputColorSpace = THREE.SRGBColorSpace;
  document.body.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.add(makeBackground());
  scene.add(rig.mesh);
  const camera = new THREE.PerspectiveCamera();
  frameHead(camera, rig, W / H);
  const gl = renderer.getContext();
  const toBase64 = (bytes) => {
    let s = '';
    for (let i = 0; i < bytes.length; i += 0x8000) s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
    return btoa(s);
  };
  // The frame's RGBA, rows top down as in a PNG.
  window.drawFrame = (frame) => {
    rig.apply(rig.resolve({ mask: Uint8Array.from(frame.mask), values: Int32Array.from(frame.values), viseme: frame.viseme }));
    renderer.render(scene, camera);
    const up = new Uint8Array(W * H * 4), out = new Uint8Array(W * H * 4);
    gl.readPixels(0, 0, W, H, gl.RGBA, gl.UNSIGNED_BYTE, up);
    for (let y = 0; y < H; ++y) out.set(up.subarray((H - 1 - y) * W * 4, (H - y) * W * 4), y * W * 4);
    return { rgba: toBase64(out), png: renderer.domElement.toDataURL('image/png') };
  };
  // A PNG's RGBA through a 2D canvas (no colour management: the file carries no profile).
  window.readPng = async (url) => {
    const img = new Image();
    img.src = url;
    await img.decode();
    const c = document.createElement('canvas');
    c.width = img.width;
    c.height = img.height;
    const g = c.getContext('2d', { colorSpace: 'srgb' });
    g.drawImage(img, 0, 0);
    return { width: img.width, height: img.height, rgba: toBase64(g.getImageData(0, 0, img.width, img.height).data) };
  };
  window.ready = { vertices: rig.vertexCount, gl: gl.getParameter(gl.VERSION), samples: gl.getParameter(gl.SAMPLES) };
} catch (e) {
  window.ready = { error: String(e && e.stack || e) };
}
</script></head><body style="margin:0"></body></html>`;

const TYPES = { '.js': 'text/javascript', '.json': 'application/json', '.wasm': 'application/wasm', '.png': 'image/png', '.glb': 'model/gltf-binary', '.frag': 'text/plain' };

function renderNative() {
  return runRigGolden(OUT_DIR, 'frames.json', ['--render', OUT_DIR, `${WIDTH}x${HEIGHT}`]).frames;
}

// The mean absolute difference of all channels and the share of pixels with a channel more
// than FAR_LEVEL apart (the alpha channel left out: the web canvas has none).
function compare(a, b) {
  assert.equal(a.length, b.length);
  let sum = 0, far = 0, worst = 0;
  for (let i = 0; i < a.length; i += 4) {
    let m = 0;
    for (let c = 0; c < 3; ++c) {
      const d = Math.abs(a[i + c] - b[i + c]);
      sum += d;
      m = Math.max(m, d);
    }
    if (m > FAR_LEVEL) far++;
    worst = Math.max(worst, m);
  }
  const pixels = a.length / 4;
  return { mean: sum / (3 * pixels), far: far / pixels, worst };
}

const fromBase64 = (s) => new Uint8Array(Buffer.from(s, 'base64'));
const fmt = (d) => `mean ${d.mean.toFixed(3)}/255, far pixels ${(100 * d.far).toFixed(3)}%, worst ${d.worst}`;

let frames, browser, page;
const pictures = [];

before(async () => {
  frames = renderNative();
  browser = await chromium.launch({
    executablePath: CHROMIUM,
    headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--disable-background-networking', '--disable-component-update'],
  });
  page = await browser.newPage({ viewport: { width: WIDTH, height: HEIGHT }, deviceScaleFactor: 1 });
  page.on('console', (m) => console.log(`# page ${m.type()}: ${m.text()}`));
  page.on('pageerror', (e) => console.log(`# page error: ${e.message}`));
  await page.route(`${ORIGIN}/**`, async (route) => {
    const url = new URL(route.request().url());
    let file = null;
    if (url.pathname === '/') return route.fulfill({ status: 200, contentType: 'text/html', body: PAGE });
    if (url.pathname === '/head.glb') file = HEAD;
    else if (url.pathname.startsWith('/web/')) file = path.join(WEB_ROOT, url.pathname.slice(5));
    else if (url.pathname.startsWith('/native/')) file = path.join(OUT_DIR, path.basename(url.pathname));
    if (!file || !fs.existsSync(file)) return route.fulfill({ status: 404, body: `${url.pathname}: not found` });
    return route.fulfill({ status: 200, contentType: TYPES[path.extname(file)] || 'application/octet-stream', body: fs.readFileSync(file) });
  });
  await page.goto(`${ORIGIN}/`);
  await page.waitForFunction(() => window.ready, null, { timeout: 60000 });
  const ready = await page.evaluate(() => window.ready);
  console.log(`# browser: ${JSON.stringify(ready)}`);
  if (ready.error) throw new Error(`the page failed: ${ready.error}`);
  for (const [k, frame] of frames.entries()) {
    const web = await page.evaluate((f) => window.drawFrame(f), frame);
    fs.writeFileSync(path.join(OUT_DIR, `web-${k}.png`), Buffer.from(web.png.split(',')[1], 'base64'));
    const native = await page.evaluate((u) => window.readPng(u), `${ORIGIN}/native/frame-${k}.png`);
    assert.equal(native.width, WIDTH);
    assert.equal(native.height, HEIGHT);
    pictures.push({ name: frame.name, web: fromBase64(web.rgba), native: fromBase64(native.rgba) });
  }
});

after(async () => {
  if (browser) await browser.close();
});

test('the web viewer draws each frame as the native player does', () => {
  assert.equal(pictures.length, frames.length);
  for (const p of pictures) {
    const d = compare(p.native, p.web);
    console.log(`# ${p.name}: native against web: ${fmt(d)}`);
    assert.ok(d.mean <= MEAN_TOLERANCE, `${p.name}: mean difference ${d.mean}/255`);
    assert.ok(d.far <= FAR_TOLERANCE, `${p.name}: ${(100 * d.far).toFixed(3)}% of the pixels differ by more than ${FAR_LEVEL}`);
  }
});

test('the comparison fails on another face', () => {
  // the neutral face's native picture against the open jaw's web picture
  const neutral = pictures.find((p) => p.name === 'neutral'), open = pictures.find((p) => p.name === 'open jaw');
  assert.ok(neutral && open, 'the golden frames have "neutral" and "open jaw"');
  const d = compare(neutral.native, open.web);
  console.log(`# control (neutral native against open jaw web): ${fmt(d)}`);
  assert.ok(d.mean > MEAN_TOLERANCE || d.far > FAR_TOLERANCE, 'an open jaw passes for a neutral face');
});
