// The head asset (formats/README.md, "Head asset"): a glTF binary with Draco-compressed
// primitives and the FACECAST_face_animation extension, loaded with three.js, and the rig that
// moves it by FAP values, as player/src/face_rig.cpp does:
//   p = p0 + sum over displacement fields of (v > 0 ? v * positive : -v * negative)
//   then the rotations in FAP order, each vertex turned by weight * v * radiansPerUnit about
//   the rotation's pivot and axis; then area-weighted vertex normals.
// FAP 1 (visemes) drives the FAPs a frame does not send through the head's viseme definitions.
//
// Vertex ids in the extension count the vertices of the mesh's primitives one after another,
// each primitive in the order its Draco data decodes (the writer renumbers to that order), so
// the vertices of all primitives are put into one geometry in that order here.
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { DRACOLoader } from 'three/addons/loaders/DRACOLoader.js';

export const EXTENSION = 'FACECAST_face_animation';
export const NUM_FAPS = 68;
export const NUM_VISEMES = 15;
const MAX_BLEND = 63;

// ---------------------------------------------------------------------------------------------
// CRC-32 (the one of zlib and PNG), for the extension's bufferViewCrc32.

let crcTable = null;
function crc32(bytes) {
  if (!crcTable) {
    crcTable = new Uint32Array(256);
    for (let i = 0; i < 256; ++i) {
      let c = i;
      for (let k = 0; k < 8; ++k) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
      crcTable[i] = c >>> 0;
    }
  }
  let c = 0xffffffff;
  for (let i = 0; i < bytes.length; ++i) c = crcTable[(c ^ bytes[i]) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}

// The JSON and binary chunks of a glTF binary, checked.
function splitGlb(bytes) {
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  if (bytes.length < 20 || view.getUint32(0, true) !== 0x46546c67) throw new Error('not a glTF binary');
  if (view.getUint32(4, true) !== 2) throw new Error('not a glTF 2 binary');
  if (view.getUint32(8, true) !== bytes.length)
    throw new Error(`the header says ${view.getUint32(8, true)} bytes, the file has ${bytes.length}`);
  let at = 12, json = null, bin = null;
  while (at + 8 <= bytes.length) {
    const len = view.getUint32(at, true), type = view.getUint32(at + 4, true);
    if (at + 8 + len > bytes.length) throw new Error('a chunk runs past the end of the file');
    const data = bytes.subarray(at + 8, at + 8 + len);
    if (type === 0x4e4f534a && !json) json = JSON.parse(new TextDecoder().decode(data));
    else if (type === 0x004e4942 && !bin) bin = data;
    at += 8 + len;
  }
  if (!json) throw new Error('no JSON chunk');
  return { json, bin };
}

function checkCrcs(json, bin, ext) {
  const crcs = ext.bufferViewCrc32;
  if (!Array.isArray(crcs)) return;
  const views = json.bufferViews || [];
  if (crcs.length !== views.length) throw new Error(`${crcs.length} CRCs for ${views.length} buffer views`);
  views.forEach((v, i) => {
    const start = v.byteOffset || 0;
    if (!bin || start + v.byteLength > bin.length) throw new Error(`buffer view ${i} runs past the binary chunk`);
    if (crc32(bin.subarray(start, start + v.byteLength)) !== crcs[i] >>> 0)
      throw new Error(`buffer view ${i} is damaged (CRC-32 mismatch)`);
  });
}

// ---------------------------------------------------------------------------------------------
// Loading

function decodeTable(draco, parser, def, columns, what) {
  // columns: { NAME: 'Int16Array' | 'Uint16Array' | 'Uint32Array' }, the ones present in def
  const ids = {}, types = {};
  for (const [name, type] of Object.entries(columns)) {
    if (def.attributes && def.attributes[name] !== undefined) {
      ids[name] = def.attributes[name];
      types[name] = type;
    }
  }
  return parser.getDependency('bufferView', def.bufferView).then(
    (view) =>
      new Promise((resolve, reject) => {
        // A copy: the Draco worker takes the buffer it is given.
        draco.decodeDracoFile(
          view.slice(0),
          (geometry) => {
            const out = { count: 0 };
            for (const name of Object.keys(ids)) {
              const a = geometry.getAttribute(name);
              if (!a) return reject(new Error(`${what}: the Draco table has no ${name}`));
              out.count = a.count;
              const n = a.itemSize, arr = new Float64Array(a.count * n);
              for (let i = 0; i < a.count; ++i) {
                arr[i * n] = a.getX(i);
                if (n > 1) arr[i * n + 1] = a.getY(i);
                if (n > 2) arr[i * n + 2] = a.getZ(i);
              }
              out[name] = arr;
            }
            geometry.dispose();
            if (out.count !== def.count) reject(new Error(`${what}: ${out.count} entries, count says ${def.count}`));
            else resolve(out);
          },
          ids,
          types,
          THREE.LinearSRGBColorSpace,
          (e) => reject(new Error(`${what}: Draco: ${(e && e.message) || (typeof e === 'string' ? e : JSON.stringify(e))}`)),
        );
      }),
  );
}

// Loads a head from a URL. Options: dracoPath (folder of the Draco decoder files).
export async function loadHead(url, { dracoPath = 'vendor/draco/' } = {}) {
  const response = await fetch(url);
  if (!response.ok) throw new Error(`${url}: HTTP ${response.status}`);
  const bytes = new Uint8Array(await response.arrayBuffer());
  return parseHead(bytes, { dracoPath, name: url });
}

export async function parseHead(bytes, { dracoPath = 'vendor/draco/', name = 'head' } = {}) {
  const { json, bin } = splitGlb(bytes);
  const ext = json.extensions && json.extensions[EXTENSION];
  if (!ext) throw new Error(`${name}: no ${EXTENSION} extension: not a facecast head`);
  if (ext.version !== undefined && ext.version !== 1) throw new Error(`${name}: ${EXTENSION} version ${ext.version}, this viewer reads 1`);
  checkCrcs(json, bin, ext);

  const draco = new DRACOLoader();
  draco.setDecoderPath(dracoPath);
  const loader = new GLTFLoader();
  loader.setDRACOLoader(draco);
  const buffer = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
  const gltf = await loader.parseAsync(buffer, '');
  const parser = gltf.parser;
  const meshIndex = ext.mesh ?? 0;
  const meshDef = json.meshes[meshIndex];
  if (!meshDef) throw new Error(`${name}: ${EXTENSION}.mesh ${meshIndex} does not exist`);

  const geometries = await parser.loadGeometries(meshDef.primitives);
  const materials = await Promise.all(
    meshDef.primitives.map((p) =>
      p.material === undefined ? new THREE.MeshStandardMaterial() : parser.getDependency('material', p.material),
    ),
  );
  const parts = geometries.map((g, i) => {
    const def = meshDef.primitives[i];
    const want = json.accessors[def.attributes.POSITION].count;
    const pos = g.getAttribute('position');
    if (!pos || pos.count !== want) throw new Error(`${name}: primitive ${i} decoded ${pos ? pos.count : 0} points, the accessor says ${want}`);
    const positions = new Float32Array(pos.count * 3);
    for (let k = 0; k < pos.count; ++k) {
      positions[3 * k] = pos.getX(k);
      positions[3 * k + 1] = pos.getY(k);
      positions[3 * k + 2] = pos.getZ(k);
    }
    let index;
    if (g.index) index = Uint32Array.from(g.index.array);
    else index = Uint32Array.from({ length: pos.count }, (_, k) => k);
    const material = materials[i];
    return { name: material.name || `part${i}`, positions, index, material };
  });

  const tables = [];
  for (const [k, d] of (ext.displacements || []).entries()) {
    if (!d.count) continue;
    tables.push(
      decodeTable(draco, parser, d, { VERTEX: 'Uint32Array', POSITIVE: 'Int16Array', NEGATIVE: 'Int16Array' }, `displacement ${k} (FAP ${d.fap})`).then((t) => ({ kind: 'field', def: d, t })),
    );
  }
  for (const [k, r] of (ext.rotations || []).entries()) {
    if (!r.count) continue;
    tables.push(
      decodeTable(draco, parser, r, { VERTEX: 'Uint32Array', WEIGHT: 'Uint16Array' }, `rotation ${k} (FAP ${r.fap})`).then((t) => ({ kind: 'rotation', def: r, t })),
    );
  }
  const decoded = await Promise.all(tables);
  draco.dispose();
  return new HeadRig({ name: ext.name || name, source: ext.source || '', ext, parts, decoded });
}

// ---------------------------------------------------------------------------------------------
// The rig

function mix(h, v) {
  h = Math.imul(h ^ (v | 0), 0x01000193);
  return (h ^ (h >>> 15)) >>> 0;
}

export class HeadRig {
  constructor({ name, source, ext, parts, decoded }) {
    this.name = name;
    this.source = source;
    this.fapu = ext.fapu || {};
    this.featurePoints = ext.featurePoints || {};
    let n = 0, t = 0;
    for (const p of parts) {
      n += p.positions.length / 3;
      t += p.index.length;
    }
    this.vertexCount = n;
    this.rest = new Float32Array(3 * n);
    this.index = new Uint32Array(t);
    const groups = [];
    let vb = 0, ib = 0;
    for (const [i, p] of parts.entries()) {
      this.rest.set(p.positions, 3 * vb);
      for (let k = 0; k < p.index.length; ++k) this.index[ib + k] = p.index[k] + vb;
      groups.push({ start: ib, count: p.index.length, materialIndex: i });
      vb += p.positions.length / 3;
      ib += p.index.length;
    }

    const check = (ids, what) => {
      for (const v of ids) if (v >= n) throw new Error(`${name}: ${what} names vertex ${v} of ${n}`);
    };
    this.covered = new Uint8Array(NUM_FAPS + 1);
    this.fields = [];
    this.rotations = [];
    for (const { kind, def, t } of decoded) {
      const ids = Uint32Array.from(t.VERTEX);
      check(ids, `${kind} of FAP ${def.fap}`);
      if (def.fap < 3 || def.fap > NUM_FAPS) continue;
      if (kind === 'field') {
        const pos = new Float32Array(3 * ids.length), neg = new Float32Array(3 * ids.length);
        // Integers of a step per field (positiveStep, negativeStep); files of the first
        // drafts had a scale for 32767 instead.
        const unit = (stepKey, scaleKey) =>
          def[stepKey] !== undefined ? { step: def[stepKey], max: Infinity } : { step: (def[scaleKey] || 0) / 32767, max: 32767 };
        const p = unit('positiveStep', 'positiveScale'), q = unit('negativeStep', 'negativeScale');
        for (let i = 0; i < 3 * ids.length; ++i) {
          pos[i] = Math.max(-p.max, t.POSITIVE[i]) * p.step;
          // without a negative field, v * positive holds on both sides: negative = -positive
          neg[i] = t.NEGATIVE ? Math.max(-q.max, t.NEGATIVE[i]) * q.step : -pos[i];
        }
        this.fields.push({ fap: def.fap, ids, pos, neg });
      } else {
        const w = new Float32Array(ids.length);
        for (let i = 0; i < ids.length; ++i) w[i] = t.WEIGHT ? t.WEIGHT[i] / 65535 : 1;
        const a = def.axis || [1, 0, 0];
        const len = Math.hypot(a[0], a[1], a[2]) || 1;
        this.rotations.push({
          fap: def.fap,
          pivot: def.pivot || [0, 0, 0],
          axis: [a[0] / len, a[1] / len, a[2] / len],
          radiansPerUnit: def.radiansPerUnit ?? 1e-5,
          ids,
          weights: w,
        });
      }
      this.covered[def.fap] = 1;
    }
    this.rotations.sort((a, b) => a.fap - b.fap);

    // Viseme definitions, for FAP 1.
    this.visemeValues = Array.from({ length: NUM_VISEMES }, () => new Float32Array(NUM_FAPS + 1));
    this.visemeMasks = Array.from({ length: NUM_VISEMES }, () => new Uint8Array(NUM_FAPS + 1));
    for (const v of ext.visemes || []) {
      if (!(v.viseme >= 0 && v.viseme < NUM_VISEMES)) continue;
      for (const [fap, value] of v.faps || []) {
        if (fap < 3 || fap > NUM_FAPS) continue;
        this.visemeValues[v.viseme][fap] = value;
        this.visemeMasks[v.viseme][fap] = 1;
      }
    }

    this.#buildNormalGroups();

    this.positions = new Float32Array(this.rest);
    this.normals = new Float32Array(3 * n);
    this.current = new Float32Array(NUM_FAPS + 1).fill(NaN);

    const geometry = new THREE.BufferGeometry();
    this.positionAttr = new THREE.BufferAttribute(this.positions, 3);
    this.normalAttr = new THREE.BufferAttribute(this.normals, 3);
    this.positionAttr.setUsage(THREE.DynamicDrawUsage);
    this.normalAttr.setUsage(THREE.DynamicDrawUsage);
    geometry.setAttribute('position', this.positionAttr);
    geometry.setAttribute('normal', this.normalAttr);
    geometry.setIndex(new THREE.BufferAttribute(this.index, 1));
    for (const g of groups) geometry.addGroup(g.start, g.count, g.materialIndex);
    this.geometry = geometry;
    this.parts = parts.map((p) => p.name);
    this.mesh = new THREE.Mesh(geometry, parts.map((p) => p.material));
    this.mesh.name = this.name;
    this.apply(new Float32Array(NUM_FAPS + 1));
    geometry.computeBoundingBox();
    geometry.computeBoundingSphere();
  }

  // Vertices that share a position and move alike share a normal (seams between parts).
  #buildNormalGroups() {
    const n = this.vertexCount;
    const motion = new Uint32Array(n).fill(0x811c9dc5);
    const q = (x, step) => Math.round(x / step) | 0;
    for (const f of this.fields)
      for (let i = 0; i < f.ids.length; ++i) {
        let h = mix(motion[f.ids[i]], f.fap);
        for (let c = 0; c < 3; ++c) h = mix(mix(h, q(f.pos[3 * i + c], 1e-9)), q(f.neg[3 * i + c], 1e-9));
        motion[f.ids[i]] = h;
      }
    for (const r of this.rotations)
      for (let i = 0; i < r.ids.length; ++i) motion[r.ids[i]] = mix(mix(motion[r.ids[i]], 1000 + r.fap), q(r.weights[i], 1e-4));
    const groupOf = new Uint32Array(n);
    const seen = new Map();
    let groups = 0;
    const p = this.rest;
    for (let v = 0; v < n; ++v) {
      const key = `${motion[v]}:${p[3 * v]}:${p[3 * v + 1]}:${p[3 * v + 2]}`;
      let g = seen.get(key);
      if (g === undefined) {
        g = groups++;
        seen.set(key, g);
      }
      groupOf[v] = g;
    }
    this.groupOf = groupOf;
    this.groupSums = new Float32Array(3 * groups);
  }

  // The low-level values (Float32Array by FAP number) a decoded frame stands for: the FAPs it
  // sends, and for the others FAP 1's viseme blend through the head's viseme definitions.
  resolve(frame) {
    const out = new Float32Array(NUM_FAPS + 1);
    for (let f = 3; f <= NUM_FAPS; ++f) if (frame.mask[f]) out[f] = frame.values[f];
    if (frame.mask[1]) {
      const clamp = (x, lo, hi) => Math.min(hi, Math.max(lo, x));
      const s1 = clamp(frame.viseme.select1, 0, NUM_VISEMES - 1), s2 = clamp(frame.viseme.select2, 0, NUM_VISEMES - 1);
      const b = clamp(frame.viseme.blend, 0, MAX_BLEND) / MAX_BLEND;
      const v1 = this.visemeValues[s1], v2 = this.visemeValues[s2];
      const m1 = this.visemeMasks[s1], m2 = this.visemeMasks[s2];
      for (let f = 3; f <= NUM_FAPS; ++f) {
        if (frame.mask[f] || !(m1[f] || m2[f])) continue;
        out[f] = v1[f] * b + v2[f] * (1 - b);
      }
    }
    return out;
  }

  // Deforms the mesh to these values (Float32Array by FAP number). Returns false if nothing
  // changed since the last call.
  apply(values) {
    let same = true;
    for (let f = 3; f <= NUM_FAPS; ++f)
      if (values[f] !== this.current[f]) {
        same = false;
        break;
      }
    if (same) return false;
    this.current.set(values);
    const p = this.positions;
    p.set(this.rest);
    for (const f of this.fields) {
      const x = values[f.fap];
      if (!x) continue;
      const field = x > 0 ? f.pos : f.neg, s = Math.abs(x);
      const ids = f.ids;
      for (let i = 0; i < ids.length; ++i) {
        const v = 3 * ids[i];
        p[v] += s * field[3 * i];
        p[v + 1] += s * field[3 * i + 1];
        p[v + 2] += s * field[3 * i + 2];
      }
    }
    for (const r of this.rotations) {
      const angle = values[r.fap] * r.radiansPerUnit;
      if (!angle) continue;
      const [ax, ay, az] = r.axis, [px, py, pz] = r.pivot;
      let lastW = -1, m = null;
      for (let i = 0; i < r.ids.length; ++i) {
        const w = r.weights[i];
        if (w <= 0) continue;
        if (w !== lastW) {
          // Rodrigues' rotation matrix about the unit axis (right-handed)
          const a = angle * Math.min(1, w), c = Math.cos(a), s = Math.sin(a), t = 1 - c;
          m = [t * ax * ax + c, t * ax * ay - s * az, t * ax * az + s * ay,
            t * ax * ay + s * az, t * ay * ay + c, t * ay * az - s * ax,
            t * ax * az - s * ay, t * ay * az + s * ax, t * az * az + c];
          lastW = w;
        }
        const v = 3 * r.ids[i];
        const x = p[v] - px, y = p[v + 1] - py, z = p[v + 2] - pz;
        p[v] = m[0] * x + m[1] * y + m[2] * z + px;
        p[v + 1] = m[3] * x + m[4] * y + m[5] * z + py;
        p[v + 2] = m[6] * x + m[7] * y + m[8] * z + pz;
      }
    }
    this.#computeNormals();
    this.positionAttr.needsUpdate = true;
    this.normalAttr.needsUpdate = true;
    return true;
  }

  #computeNormals() {
    const p = this.positions, idx = this.index, g = this.groupOf, s = this.groupSums;
    s.fill(0);
    for (let t = 0; t < idx.length; t += 3) {
      const a = 3 * idx[t], b = 3 * idx[t + 1], c = 3 * idx[t + 2];
      const ux = p[b] - p[a], uy = p[b + 1] - p[a + 1], uz = p[b + 2] - p[a + 2];
      const wx = p[c] - p[a], wy = p[c + 1] - p[a + 1], wz = p[c + 2] - p[a + 2];
      const nx = uy * wz - uz * wy, ny = uz * wx - ux * wz, nz = ux * wy - uy * wx;
      for (let k = 0; k < 3; ++k) {
        const q = 3 * g[idx[t + k]];
        s[q] += nx;
        s[q + 1] += ny;
        s[q + 2] += nz;
      }
    }
    const nrm = this.normals;
    for (let v = 0; v < this.vertexCount; ++v) {
      const q = 3 * g[v];
      const x = s[q], y = s[q + 1], z = s[q + 2];
      const l = Math.hypot(x, y, z);
      if (l > 0) {
        nrm[3 * v] = x / l;
        nrm[3 * v + 1] = y / l;
        nrm[3 * v + 2] = z / l;
      } else {
        nrm[3 * v] = 0;
        nrm[3 * v + 1] = 0;
        nrm[3 * v + 2] = 1;
      }
    }
  }
}
