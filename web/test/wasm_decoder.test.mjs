// The FBA decoder compiled to WebAssembly (build/web/js/fba_decoder_wasm.js, by web/build.sh)
// against the conformance material: the independent encoder's vectors in
// ../shared/conformance-vectors and the decode cases of conformance/testcases must decode to
// exactly their reference.fap; planes pushed one at a time as the live protocol sends them must
// give the same frames; corrupt streams must fail with the bit offset. Also the publisher's
// resampler and the protocol helpers.
//
//   node --test web/test/wasm_decoder.test.mjs
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { test } from 'node:test';
import { fileURLToPath } from 'node:url';
import { frameDifference, parseFap } from './lib/fap.mjs';
import { readFacecastOgg } from './lib/ogg.mjs';

const HERE = path.dirname(fileURLToPath(import.meta.url));
const ROOT = path.resolve(HERE, '../..');
const SHARED = process.env.FACECAST_SHARED_DIR || path.resolve(ROOT, '../shared');
const VECTORS = path.join(SHARED, 'conformance-vectors');
const CASES = path.join(ROOT, 'conformance/testcases');
const WEB = process.env.FACECAST_WEB_DIR || path.join(ROOT, 'build/web');  // what web/build.sh made
const MODULE = path.join(WEB, 'js/fba_decoder.js');

if (!fs.existsSync(MODULE)) throw new Error(`${MODULE} is missing: run web/build.sh first`);
const { FbaDecoder, FbaError, loadFbaModule } = await import(MODULE);
const { Resampler, toS16 } = await import(path.join(WEB, 'js/resampler.js'));
const protocol = await import(path.join(WEB, 'js/protocol.js'));
const wasm = await loadFbaModule();

const read = (f) => new Uint8Array(fs.readFileSync(f));

// Decodes a whole fba_object stream, pushed in pieces of `piece` bytes (all at once by default).
function decodeFile(bytes, { piece = 0, fillSymmetric = false, interpolation = null } = {}) {
  const d = new FbaDecoder(wasm, { expectStartCode: true, fillSymmetric });
  if (interpolation) d.setInterpolation(interpolation);
  const frames = [];
  try {
    const step = piece || bytes.length;
    for (let at = 0; at < bytes.length; at += step) {
      d.push(bytes.subarray(at, at + step));
      for (let f = d.next(); f; f = d.next()) frames.push(f);
    }
    d.finish();
    for (let f = d.next(); f; f = d.next()) frames.push(f);
    return { frames, fps: d.fps, ended: d.ended };
  } finally {
    d.destroy();
  }
}

function assertFramesEqual(frames, ref, what) {
  assert.equal(frames.length, ref.frames.length, `${what}: ${frames.length} frames, reference.fap has ${ref.frames.length}`);
  frames.forEach((f, k) => {
    const diff = frameDifference(f, ref.frames[k]);
    assert.equal(diff, null, `${what}: frame ${k}: ${diff}`);
  });
}

// `count` bits of `bytes` from bit `offset` on, as bytes of their own (most significant first).
function sliceBits(bytes, offset, count) {
  const out = new Uint8Array(Math.ceil(count / 8));
  for (let i = 0; i < count; ++i) {
    const b = offset + i;
    if ((bytes[b >> 3] >> (7 - (b & 7))) & 1) out[i >> 3] |= 0x80 >> (i & 7);
  }
  return out;
}

// codec::scale_fap_value: round(v * q / 1024), halves away from zero.
const scaled = (v, q) => Math.sign(v * q) * Math.floor((Math.abs(v * q) + 512) / 1024);

const caseDirs = (dir) =>
  fs.existsSync(dir)
    ? fs.readdirSync(dir).filter((d) => fs.existsSync(path.join(dir, d, 'case.json'))).sort().map((d) => path.join(dir, d))
    : [];

test('lips_speech_q1: stream.fba decodes to exactly reference.fap', () => {
  const dir = path.join(VECTORS, 'lips_speech_q1');
  const { frames, fps, ended } = decodeFile(read(path.join(dir, 'stream.fba')));
  const ref = parseFap(fs.readFileSync(path.join(dir, 'reference.fap'), 'utf8'));
  assert.equal(frames.length, 250);
  assert.equal(fps, 25);
  assert.ok(ended, 'the end code was read');
  assert.ok(frames[0].intra);
  assertFramesEqual(frames, ref, 'lips_speech_q1');
  // the mouth moves: open_jaw takes many values
  assert.ok(new Set(frames.map((f) => f.values[3])).size > 20);
});

test('every conformance vector of the independent encoder decodes to its reference.fap', async (t) => {
  const dirs = caseDirs(VECTORS);
  assert.ok(dirs.length >= 24, `${dirs.length} vectors in ${VECTORS}`);
  for (const dir of dirs) {
    await t.test(path.basename(dir), () => {
      const { frames } = decodeFile(read(path.join(dir, 'stream.fba')));
      assertFramesEqual(frames, parseFap(fs.readFileSync(path.join(dir, 'reference.fap'), 'utf8')), path.basename(dir));
    });
  }
});

test('conformance/testcases: the decode cases (.fba) decode to exactly reference.fap', async (t) => {
  let n = 0;
  for (const dir of caseDirs(CASES)) {
    const info = JSON.parse(fs.readFileSync(path.join(dir, 'case.json'), 'utf8'));
    if (info.kind !== 'decode' || !info.input.endsWith('.fba')) continue;
    n++;
    await t.test(path.basename(dir), () => {
      const { frames } = decodeFile(read(path.join(dir, info.input)));
      assertFramesEqual(frames, parseFap(fs.readFileSync(path.join(dir, info.reference), 'utf8')), path.basename(dir));
    });
  }
  assert.ok(n >= 15, `only ${n} decode cases in ${CASES}`);
});

test('streaming: a stream pushed 7 bytes at a time gives the same frames', () => {
  const bytes = read(path.join(VECTORS, 'long_lips_q2', 'stream.fba'));
  const whole = decodeFile(bytes).frames;
  const pieces = decodeFile(bytes, { piece: 7 }).frames;
  assert.equal(pieces.length, whole.length);
  pieces.forEach((f, k) => assert.equal(frameDifference(f, whole[k]), null, `frame ${k}`));
});

test('live: planes one at a time (push_plane, no start code) decode as the whole stream does', () => {
  for (const name of ['lips_speech_q1', 'visemes_lips_q1', 'mask_changes_q2']) {
    const dir = path.join(VECTORS, name);
    const bytes = read(path.join(dir, 'stream.fba'));
    const whole = decodeFile(bytes).frames;
    const live = new FbaDecoder(wasm, { expectStartCode: false, fillSymmetric: false });
    const got = [];
    for (const f of whole) {
      live.pushPlane(sliceBits(bytes, f.bitOffset, f.bitCount), f.bitCount);
      const g = live.next();
      assert.ok(g, `${name}: plane ${f.number} decoded at once`);
      assert.equal(live.next(), null);
      got.push(g);
    }
    live.destroy();
    assertFramesEqual(got, parseFap(fs.readFileSync(path.join(dir, 'reference.fap'), 'utf8')), `${name} (live)`);
  }
});

test('live: the FBA packets of container_ogg, as the server would send them, decode to reference.fap', () => {
  const dir = path.join(CASES, 'container_ogg');
  const clip = readFacecastOgg(read(path.join(dir, 'stream.ogg')));
  const ref = parseFap(fs.readFileSync(path.join(dir, 'reference.fap'), 'utf8'));
  assert.ok(clip.face.length > 0 && clip.audio.length > 0);
  assert.ok(clip.face[0].intra, 'the first plane is intra');
  const d = new FbaDecoder(wasm, { expectStartCode: false, fillSymmetric: false });
  const got = [];
  for (const p of clip.face) {
    d.pushPlane(p.plane, p.bits);
    const f = d.next();
    assert.ok(f);
    assert.equal(f.number, p.frame, 'the decoder counts frames as the packets do');
    assert.equal(f.intra, p.intra);
    got.push(f);
  }
  d.destroy();
  assertFramesEqual(got, ref, 'container_ogg');
  // the audio on the same clock: packets of 20 ms ending at multiples of 960 less the pre-skip
  assert.equal(clip.audio[1].end - clip.audio[0].end, 960);
});

// container_ogg with an interpolation table appended to its FBA header (formats/README.md),
// on a page of its own rebuilt (the test reader does not check page checksums).
function withTable(bytes, table) {
  for (let at = 0; at + 27 <= bytes.length;) {
    const n = bytes[at + 26];
    const body = at + 27 + n;
    const len = bytes.subarray(at + 27, body).reduce((a, b) => a + b, 0);
    if (new TextDecoder().decode(bytes.subarray(body, body + 8)) === 'FBAHead\0') {
      const ext = new Uint8Array(1 + 4 * table.length);
      const view = new DataView(ext.buffer);
      ext[0] = table.length;
      table.forEach(([d, s, q], i) => {
        ext[1 + 4 * i] = d;
        ext[2 + 4 * i] = s;
        view.setInt16(3 + 4 * i, q, true);
      });
      const head = bytes.subarray(at, at + 26);
      const packet = new Uint8Array([...bytes.subarray(body, body + len), ...ext]);
      return new Uint8Array([...head, 1, packet.length, ...packet, ...bytes.subarray(body + len)]);
    }
    at = body + len;
  }
  throw new Error('no FBA header');
}

test('live: a stream\'s table read from its FBA header and given to the decoder derives its FAPs', () => {
  const bytes = read(path.join(CASES, 'container_ogg', 'stream.ogg'));
  assert.deepEqual(readFacecastOgg(bytes).interpolation, [], 'no table in the header of before');
  const table = [[19, 4, 512], [20, 19, -1024]];
  const clip = readFacecastOgg(withTable(bytes, table));
  assert.deepEqual(clip.interpolation, table);
  const d = new FbaDecoder(wasm, { expectStartCode: false });
  d.setInterpolation(clip.interpolation);
  let n = 0;
  for (const p of clip.face) {
    d.pushPlane(p.plane, p.bits);
    for (let f = d.next(); f; f = d.next(), ++n) {
      assert.equal(f.mask[19] && f.mask[20], 1, `frame ${f.number}: 19 and 20 derived`);
      assert.equal(f.values[19], scaled(f.values[4], 512));
      assert.equal(f.values[20], 0 - f.values[19]);
    }
  }
  d.destroy();
  assert.equal(n, clip.face.length);
});

test('a late joiner: starting at a later intra plane of a live stream', () => {
  const dir = path.join(VECTORS, 'mask_changes_q1');
  const bytes = read(path.join(dir, 'stream.fba'));
  const whole = decodeFile(bytes).frames;
  const start = whole.findIndex((f, k) => k > 0 && f.intra);
  assert.ok(start > 0);
  // a predictive plane first is an error (the viewer drops planes until an intra one)
  const bad = new FbaDecoder(wasm, { expectStartCode: false });
  const p = whole[start - 1];
  assert.throws(() => {
    bad.pushPlane(sliceBits(bytes, p.bitOffset, p.bitCount), p.bitCount);
    bad.next();
  }, FbaError);
  assert.ok(bad.error.length > 0);
  bad.destroy();
  const d = new FbaDecoder(wasm, { expectStartCode: false, fillSymmetric: false });
  for (const f of whole.slice(start)) {
    d.pushPlane(sliceBits(bytes, f.bitOffset, f.bitCount), f.bitCount);
    const g = d.next();
    const diff = frameDifference({ ...g, number: f.number }, f);
    assert.equal(diff, null, `frame ${f.number}: ${diff}`);
  }
  d.destroy();
});

test('fill_symmetric copies the left side into the absent right side', () => {
  const dir = path.join(CASES, 'symmetric_left_only');
  const bytes = read(path.join(dir, 'stream.fba'));
  const asCoded = decodeFile(bytes).frames;
  const filled = decodeFile(bytes, { fillSymmetric: true }).frames;
  assert.equal(filled.length, asCoded.length);
  assert.ok(filled.every((f) => f.symmetricFilled > 0));
  for (let k = 0; k < filled.length; ++k) {
    const a = asCoded[k], b = filled[k];
    let extra = 0;
    for (let n = 1; n <= 68; ++n) {
      if (a.mask[n]) assert.equal(b.values[n], a.values[n], `frame ${k} FAP ${n} kept`);
      else if (b.mask[n]) extra++;
    }
    assert.equal(extra, b.symmetricFilled);
  }
});

test('fc_set_interpolation: the stream\'s table derives what it leaves out, in order', () => {
  // lips_speech_q1 sends 3-18 and 51-60: eyelids 19 and 20 are derived (20 from the derived 19,
  // before the mirror fill would copy it), 51 is sent and wins over its entry.
  const bytes = read(path.join(VECTORS, 'lips_speech_q1', 'stream.fba'));
  const ref = parseFap(fs.readFileSync(path.join(VECTORS, 'lips_speech_q1', 'reference.fap'), 'utf8'));
  const plain = decodeFile(bytes, { fillSymmetric: true }).frames;
  const table = [[19, 4, 512], [20, 19, -1024], [51, 5, 870]];
  const { frames } = decodeFile(bytes, { fillSymmetric: true, interpolation: table });
  assert.equal(frames.length, ref.frames.length);
  frames.forEach((f, k) => {
    assert.equal(plain[k].mask[19], 0, `frame ${k}: no 19 without the table`);
    assert.equal(f.mask[19], 1, `frame ${k}: 19 derived`);
    assert.equal(f.values[19], scaled(f.values[4], 512), `frame ${k}: 19 = 0.5 x 4`);
    assert.equal(f.values[20], 0 - f.values[19], `frame ${k}: 20 = -19`);
    assert.equal(f.symmetricFilled, plain[k].symmetricFilled + 2);
    for (let n = 1; n <= 68; ++n)
      if (n !== 19 && n !== 20) assert.equal(f.values[n], plain[k].values[n], `frame ${k} FAP ${n} as without`);
  });
  // An empty table is no table; as coded (no fill) the table does nothing.
  assert.deepEqual(decodeFile(bytes, { fillSymmetric: true, interpolation: [] }).frames, plain);
  const asCoded = decodeFile(bytes, { interpolation: table }).frames;
  assertFramesEqual(asCoded, ref, 'lips_speech_q1 with a table, not filled');
});

test('fc_set_interpolation refuses a bad table with the entry, and the decoder stays failed', () => {
  const bad = [
    [[[51, 4, 870], [51, 5, 870]], /entry 1 .*derived twice/],
    [[[8, 4, 870], [4, 8, 1024]], /entry 1 .*cycle/],
    [[[51, 2, 870]], /entry 0 .*3\.\.68/],
    [[[51, 4, 5000]], /scale_q10 5000/],
  ];
  for (const [table, why] of bad) {
    const d = new FbaDecoder(wasm, { expectStartCode: true });
    assert.throws(() => d.setInterpolation(table), (e) => e instanceof FbaError && why.test(e.message));
    assert.match(d.error, why);
    assert.throws(() => d.push(new Uint8Array([0])), FbaError, 'stays failed');
    d.destroy();
  }
  const d = new FbaDecoder(wasm, { expectStartCode: true });
  assert.throws(() => d.setInterpolation([[51, 4]]), /entry 0/);
  assert.throws(() => d.setInterpolation({}), /must be an array/);
  d.destroy();
});

test('corrupt streams fail with the bit offset, and the decoder stays failed', async (t) => {
  // the reject cases the decoder itself refuses, as facecast-fba decode does (bad_stuffing and
  // time_code_range are findings of facecast-conform check, which decoders may accept)
  const reject = ['bad_start_code', 'truncated', 'no_end_code', 'marker_zero', 'dct_coding', 'bap_only', 'predictive_first', 'frame_rate_zero'];
  for (const name of reject) {
    await t.test(name, () => {
      const bytes = read(path.join(CASES, name, 'stream.fba'));
      const d = new FbaDecoder(wasm, { expectStartCode: true });
      assert.throws(
        () => {
          d.push(bytes);
          while (d.next());
          d.finish();
          while (d.next());
        },
        (e) => e instanceof FbaError && /^bit \d+ \(byte \d+\)/.test(e.message),
      );
      assert.match(d.error, /^bit \d+/);
      assert.throws(() => d.push(new Uint8Array([0])), FbaError, 'stays failed');
      d.destroy();
    });
  }
});

test('the resampler: 48 and 44.1 kHz to 16 kHz keep speech frequencies and remove what would alias', () => {
  const tone = (rate, hz, seconds) => Float32Array.from({ length: Math.round(rate * seconds) }, (_, i) => 0.5 * Math.sin((2 * Math.PI * hz * i) / rate));
  const rms = (x) => Math.sqrt(x.reduce((s, v) => s + v * v, 0) / x.length);
  for (const rate of [48000, 44100]) {
    for (const [hz, passes] of [[300, true], [1000, true], [3400, true], [5500, true], [6500, null], [10000, false], [14000, false]]) {
      const r = new Resampler(rate, 16000);
      const input = tone(rate, hz, 1);
      // in blocks of 128 as an AudioWorklet gets them
      const parts = [];
      for (let at = 0; at < input.length; at += 128) parts.push(r.process(input.subarray(at, at + 128)));
      const out = Float32Array.from(parts.flatMap((p) => Array.from(p)));
      assert.ok(Math.abs(out.length - 16000) <= 20, `${rate} Hz: ${out.length} samples for 1 s`);
      const level = rms(out.subarray(800, 15000)) / (0.5 / Math.SQRT2);
      if (passes) assert.ok(level > 0.97 && level < 1.03, `${rate} Hz, ${hz} Hz tone: level ${level.toFixed(3)}`);
      else if (passes === null) assert.ok(level > 0.7 && level < 1.03, `${rate} Hz, ${hz} Hz tone (transition band): level ${level.toFixed(3)}`);
      else assert.ok(level < 0.01, `${rate} Hz, ${hz} Hz tone should be removed: level ${level.toFixed(3)}`);
    }
  }
  assert.deepEqual(Array.from(toS16(Float32Array.from([0, 1, -1, 2, 0.5]))), [0, 32767, -32768, 32767, 16384]);
});

test('protocol: the binary header, face payloads, Opus packet durations', () => {
  const m = protocol.makeBinary(2, 1, 123456789012, new Uint8Array([1, 2, 3]));
  const p = protocol.parseBinary(m.buffer);
  assert.deepEqual([p.type, p.flags, p.timestamp, Array.from(p.payload)], [2, 1, 123456789012, [1, 2, 3]]);
  const neg = protocol.parseBinary(protocol.makeBinary(1, 0, -312, new Uint8Array(0)));
  assert.equal(neg.timestamp, -312);
  const face = protocol.parseFacePayload(protocol.makeFacePayload(7, 13, new Uint8Array([0xff, 0xf8])));
  assert.deepEqual([face.frame, face.bits, face.plane.length], [7, 13, 2]);
  assert.throws(() => protocol.parseFacePayload(protocol.makeFacePayload(7, 17, new Uint8Array([0xff, 0xf8]))));
  // TOC bytes: SILK WB 20 ms, CELT FB 20 ms, CELT 10 ms x2 (code 1), code 3 with 3 frames of 20 ms
  assert.equal(protocol.opusPacketSamples(new Uint8Array([0x48])), 960);
  assert.equal(protocol.opusPacketSamples(new Uint8Array([0xf8])), 960);
  assert.equal(protocol.opusPacketSamples(new Uint8Array([0xf1])), 960);
  assert.equal(protocol.opusPacketSamples(new Uint8Array([0x4b, 0x03])), 2880);
  assert.equal(protocol.frameTime(3, 25), 5760);
  assert.equal(protocol.roomUrl('demo', 'view', { base: { protocol: 'https:', host: 'h:1' } }), 'wss://h:1/room/demo?role=view');
  assert.throws(() => protocol.roomUrl('bad name', 'view', { base: { protocol: 'http:', host: 'h' } }));
});
