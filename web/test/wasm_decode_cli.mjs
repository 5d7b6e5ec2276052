// The WebAssembly FBA decoder as a command line, for the conformance runner:
//   facecast-conform run --decoder 'node web/test/wasm_decode_cli.mjs {input} {output}'
// Reads a .fba (an fba_object stream) or a facecast .ogg (its FBA packets, pushed as the live
// protocol's planes) and writes the planes as coded to a .fap. Exit status 1 with a one-line
// reason on corrupt input.
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { formatFap } from './lib/fap.mjs';
import { readFacecastOgg } from './lib/ogg.mjs';

const ROOT = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
const WEB = process.env.FACECAST_WEB_DIR || path.join(ROOT, 'build/web');
const { FbaDecoder, loadFbaModule } = await import(path.join(WEB, 'js/fba_decoder.js'));

const [input, output] = process.argv.slice(2);
if (!input || !output) {
  console.error('usage: wasm_decode_cli.mjs IN.fba|IN.ogg OUT.fap');
  process.exit(2);
}
const wasm = await loadFbaModule();
const bytes = new Uint8Array(fs.readFileSync(input));
const frames = [];
let fps = 25;
try {
  if (input.endsWith('.ogg')) {
    const clip = readFacecastOgg(bytes);
    const d = new FbaDecoder(wasm, { expectStartCode: false, fillSymmetric: false });
    for (const p of clip.face) {
      d.pushPlane(p.plane, p.bits);
      for (let f = d.next(); f; f = d.next()) frames.push(f);
    }
    fps = d.fps || clip.fps;
  } else {
    const d = new FbaDecoder(wasm, { expectStartCode: true, fillSymmetric: false });
    d.push(bytes);
    d.finish();
    for (let f = d.next(); f; f = d.next()) frames.push(f);
    fps = d.fps || 25;
  }
} catch (e) {
  console.error(`wasm_decode_cli: ${input}: ${e.message}`);
  process.exit(1);
}
fs.writeFileSync(output, formatFap(frames, { name: 'wasm', fps }));
