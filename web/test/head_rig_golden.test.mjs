// The web client's head reader and rig (web/src/js/head_rig.js) against the C++ FaceRig
// (player/): tests/player/face_rig_golden.cpp deforms the default head for a few FAP frames and
// writes the frames with the vertices it got; HeadRig reads the same head file with three.js's
// glTF and Draco loaders, runs the same frames, and must give the same vertex positions within
// POSITION_TOLERANCE of the head's size and the same normals within NORMAL_TOLERANCE.
//
//   node --test web/test/head_rig_golden.test.mjs
// Environment: FACECAST_RIG_GOLDEN_TOOL (default build/bin/facecast_rig_golden),
// FACECAST_HEAD (default build/share/facecast/head.glb), FACECAST_TEST_OUTPUT (where the JSON
// goes, default build/test-output).
//
// three.js decodes Draco in a Web Worker, which node does not have: installDracoWorker() runs
// the worker's code in a vm context of this thread instead, and serves the decoder files from
// web/node_modules (what web/build.sh copies into build/web/vendor/draco).
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { test } from 'node:test';
import { fileURLToPath, pathToFileURL } from 'node:url';
import vm from 'node:vm';
import { HEAD, ROOT, TEST_OUTPUT, runRigGolden } from './lib/rig_golden.mjs';

const DRACO_DIR = path.join(ROOT, 'web/node_modules/three/examples/jsm/libs/draco');

// Both rigs keep positions in 32-bit floats; the C++ one sums in float, the JavaScript one in
// double and rounds on each store, so they differ by a few float steps of the coordinates
// (about 1e-7 of the head's size). 1e-5 of the head's size (a few micrometres on a 25 cm
// head) leaves room for that and still fails on any real difference in the rig: a sign, a
// blend weight the other way round, a rotation about the wrong pivot.
const POSITION_TOLERANCE = 1e-5;
// Unit normals from the same triangles, summed in another order (FaceRig keeps the sums of what
// did not move): a few float steps where the triangles around a vertex agree, up to about 1e-3
// where they nearly cancel (a closing eyelid's fold). A wrong normal is off by far more.
const NORMAL_TOLERANCE = 1e-2;

function installDracoWorker() {
  const sources = new Map();
  URL.createObjectURL = (blob) => {
    const url = `blob:facecast-test/${sources.size}`;
    sources.set(url, blob.text());
    return url;
  };
  URL.revokeObjectURL = (url) => sources.delete(url);
  // three's FileLoader fetches the decoder files; a response without a body stream is what it
  // takes as it is (no progress events, which node lacks).
  globalThis.fetch = async (request) => {
    const bytes = await fs.promises.readFile(fileURLToPath(request.url));
    return {
      status: 200,
      body: undefined,
      arrayBuffer: async () => bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength),
      text: async () => bytes.toString('utf8'),
    };
  };
  // The messages are cloned both ways, as between threads, so that each side sees objects of
  // its own realm.
  globalThis.Worker = class {
    constructor(url) {
      this.onmessage = null;
      const context = vm.createContext({ console });
      context.self = context;
      context.postMessage = (data) => setImmediate(() => this.onmessage && this.onmessage({ data: structuredClone(data) }));
      this.ready = sources.get(url).then((code) => vm.runInContext(code, context)).then(() => context);
    }
    postMessage(data) {
      const copy = structuredClone(data);
      this.ready.then((context) => context.onmessage({ data: copy }));
    }
    terminate() {}
  };
}

function goldenFrames() {
  return runRigGolden(TEST_OUTPUT, 'rig_golden.json');
}

// The largest difference between two flat arrays of coordinates, and the vertex it is at.
function worst(a, b) {
  let max = 0, at = -1;
  for (let i = 0; i < a.length; ++i) {
    const d = Math.abs(a[i] - b[i]);
    if (!(d <= max)) {
      max = d;
      at = Math.floor(i / 3);
    }
  }
  return { max, at };
}

installDracoWorker();
const { parseHead, NUM_FAPS } = await import('../src/js/head_rig.js');
const golden = goldenFrames();
const rig = await parseHead(new Uint8Array(fs.readFileSync(HEAD)), {
  dracoPath: `${pathToFileURL(DRACO_DIR).href}/`,
  name: HEAD,
});

test('HeadRig reads the head the C++ reader reads', () => {
  assert.equal(rig.vertexCount, golden.vertices);
  assert.ok(golden.size > 0.05 && golden.size < 1, `a head of ${golden.size} m`);
});

for (const frame of golden.frames) {
  test(`HeadRig deforms the head as FaceRig does: ${frame.name}`, () => {
    const values = rig.resolve({
      mask: Uint8Array.from(frame.mask),
      values: Int32Array.from(frame.values),
      viseme: frame.viseme,
    });
    assert.equal(values.length, NUM_FAPS + 1);
    rig.apply(values);
    const p = worst(rig.positions, frame.positions);
    const n = worst(rig.normals, frame.normals);
    const moved = worst(rig.rest, frame.positions).max / golden.size;
    console.log(
      `# ${frame.name}: worst position difference ${(p.max / golden.size).toExponential(2)} of the head's size ` +
        `(vertex ${p.at}), worst normal difference ${n.max.toExponential(2)}; the frame moves vertices up to ${moved.toExponential(2)}`,
    );
    assert.ok(p.max <= POSITION_TOLERANCE * golden.size, `vertex ${p.at} is ${p.max} m from FaceRig's`);
    assert.ok(n.max <= NORMAL_TOLERANCE, `the normal of vertex ${n.at} is ${n.max} from FaceRig's`);
    if (frame.name !== 'neutral') assert.ok(moved > 10 * POSITION_TOLERANCE, 'the frame moves the head visibly');
  });
}
