// Plain ASCII .fap files (formats/README.md): enough to read the references of the conformance
// cases and to write what the WebAssembly decoder decodes. Tests only.

// {version, name, fps, frames: [{number, mask: Uint8Array(69), values: Int32Array(69), viseme, expression}]}
export function parseFap(text) {
  const lines = text.split(/\r?\n/).filter((l) => l.trim() && !l.startsWith('#'));
  const head = lines[0].trim().split(/\s+/);
  const out = { version: head[0], name: head.slice(1, -2).join(' '), fps: Number(head.at(-2)), frames: [] };
  for (let i = 1; i + 1 < lines.length; i += 2) {
    const flags = lines[i].trim().split(/\s+/).map(Number);
    const vals = lines[i + 1].trim().split(/\s+/).map(Number);
    const mask = new Uint8Array(69), values = new Int32Array(69);
    let k = 1;
    const f = { number: vals[0], mask, values, viseme: null, expression: null };
    for (let n = 1; n <= 68; ++n) {
      if (!flags[n - 1]) continue;
      mask[n] = 1;
      if (n === 1) {
        f.viseme = { select1: vals[k], select2: vals[k + 1], blend: vals[k + 2], define: !!vals[k + 3] };
        k += 4;
      } else if (n === 2) {
        f.expression = {
          select1: vals[k], intensity1: vals[k + 1], select2: vals[k + 2], intensity2: vals[k + 3],
          initFace: !!vals[k + 4], define: !!vals[k + 5],
        };
        k += 6;
      } else {
        values[n] = vals[k++];
      }
    }
    if (k !== vals.length) throw new Error(`.fap line ${i + 2}: ${vals.length - 1} values for the mask, expected ${k - 1}`);
    out.frames.push(f);
  }
  return out;
}

// A decoded frame (FbaDecoder.next()) as the two lines of a .fap file.
export function fapLines(f) {
  const flags = [], vals = [f.number];
  for (let n = 1; n <= 68; ++n) {
    flags.push(f.mask[n] ? 1 : 0);
    if (!f.mask[n]) continue;
    if (n === 1) vals.push(f.viseme.select1, f.viseme.select2, f.viseme.blend, f.viseme.define ? 1 : 0);
    else if (n === 2) {
      const e = f.expression;
      vals.push(e.select1, e.intensity1, e.select2, e.intensity2, e.initFace ? 1 : 0, e.define ? 1 : 0);
    } else vals.push(f.values[n]);
  }
  return `${flags.join(' ')}\n${vals.join(' ')}\n`;
}

export function formatFap(frames, { name = 'wasm', fps = 25 } = {}) {
  const rate = Number.isInteger(fps) ? fps : Number(fps.toFixed(3));
  return `2.1 ${name} ${rate} ${frames.length}\n` + frames.map(fapLines).join('');
}

// The first difference between two frames, or null.
export function frameDifference(got, want) {
  if (got.number !== want.number) return `frame number ${got.number}, expected ${want.number}`;
  for (let n = 1; n <= 68; ++n) {
    if (!!got.mask[n] !== !!want.mask[n]) return `FAP ${n} ${got.mask[n] ? 'present' : 'absent'}, expected ${want.mask[n] ? 'present' : 'absent'}`;
    if (!want.mask[n]) continue;
    if (n === 1) {
      for (const k of ['select1', 'select2', 'blend', 'define'])
        if (got.viseme[k] !== want.viseme[k]) return `FAP 1 ${k} ${got.viseme[k]}, expected ${want.viseme[k]}`;
    } else if (n === 2) {
      for (const k of ['select1', 'intensity1', 'select2', 'intensity2', 'initFace', 'define'])
        if (got.expression[k] !== want.expression[k]) return `FAP 2 ${k} ${got.expression[k]}, expected ${want.expression[k]}`;
    } else if (got.values[n] !== want.values[n]) return `FAP ${n} = ${got.values[n]}, expected ${want.values[n]}`;
  }
  return null;
}
