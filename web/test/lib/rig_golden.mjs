// The C++ side of the tests that hold the web client against the native player:
// build/bin/facecast_rig_golden (tests/player/face_rig_golden.cpp) deforms a head for the golden
// FAP frames and writes them, with the vertices, to a JSON file (and with --render, the native
// pictures of them). Environment: FACECAST_RIG_GOLDEN_TOOL (default build/bin/facecast_rig_golden),
// FACECAST_HEAD (default build/share/facecast/head.glb), FACECAST_TEST_OUTPUT (default
// build/test-output).
import { spawnSync } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

export const ROOT = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../../..');
export const BUILD = path.join(ROOT, 'build');
export const TOOL = process.env.FACECAST_RIG_GOLDEN_TOOL || path.join(BUILD, 'bin/facecast_rig_golden');
export const HEAD = process.env.FACECAST_HEAD || path.join(BUILD, 'share/facecast/head.glb');
export const TEST_OUTPUT = process.env.FACECAST_TEST_OUTPUT || path.join(BUILD, 'test-output');

// Runs the tool on HEAD into dir/name (extra arguments after it) and returns the JSON it wrote.
export function runRigGolden(dir, name, extra = []) {
  fs.mkdirSync(dir, { recursive: true });
  const out = path.join(dir, name);
  const r = spawnSync(TOOL, [HEAD, out, ...extra], { encoding: 'utf8' });
  if (r.error) throw new Error(`${TOOL}: ${r.error.message}`);
  if (r.status !== 0) throw new Error(`${TOOL} ${HEAD} ${out} ${extra.join(' ')}: exit ${r.status}: ${r.stderr.trim()}`);
  return JSON.parse(fs.readFileSync(out, 'utf8'));
}
