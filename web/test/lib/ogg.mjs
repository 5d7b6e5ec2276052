// Reads facecast's Ogg files (formats/README.md: Ogg Opus + the FBA mapping) into the media of
// the live protocol: Opus packets with their end times and FBA planes with their frame numbers
// and times, on the 48 kHz clock. For the tests and the development mock server only.
import { frameTime, opusPacketSamples } from '../../src/js/protocol.js';

export function readOggPackets(bytes) {
  const streams = new Map();  // serial -> {packets: [{data, granule}], partial: []}
  let at = 0;
  while (at + 27 <= bytes.length) {
    if (bytes[at] !== 0x4f || bytes[at + 1] !== 0x67 || bytes[at + 2] !== 0x67 || bytes[at + 3] !== 0x53)
      throw new Error(`no Ogg page at byte ${at}`);
    const view = new DataView(bytes.buffer, bytes.byteOffset + at);
    const granule = view.getBigInt64(6, true);
    const serial = view.getUint32(14, true);
    const nseg = bytes[at + 26];
    const lacing = bytes.subarray(at + 27, at + 27 + nseg);
    let data = at + 27 + nseg;
    if (!streams.has(serial)) streams.set(serial, { packets: [], partial: [] });
    const s = streams.get(serial);
    let lastComplete = -1;
    for (let i = 0; i < nseg; ++i) {
      s.partial.push(bytes.subarray(data, data + lacing[i]));
      data += lacing[i];
      if (lacing[i] < 255) {
        const len = s.partial.reduce((n, p) => n + p.length, 0);
        const packet = new Uint8Array(len);
        let o = 0;
        for (const p of s.partial) {
          packet.set(p, o);
          o += p.length;
        }
        s.partial = [];
        s.packets.push({ data: packet, granule: null });
        lastComplete = s.packets.length - 1;
      }
    }
    if (lastComplete >= 0) s.packets[lastComplete].granule = Number(granule);
    at = data;
  }
  return streams;
}

function leb128(bytes, at) {
  let v = 0, shift = 0, b;
  do {
    b = bytes[at++];
    v += (b & 0x7f) * 2 ** shift;
    shift += 7;
  } while (b & 0x80);
  return [v, at];
}

// The FBA header's interpolation table after its 16 bytes, as the hello's "interpolation":
// [[derived, source, scale_q10], ...] ([] when the header has none). Not checked here: the
// decoder's fc_set_interpolation checks it.
export function fbaHeadInterpolation(h) {
  if (h.length <= 16) return [];
  const n = h[16];
  if (h.length < 17 + 4 * n) throw new Error(`FBAHead: a table of ${n} entries in ${h.length} bytes`);
  const view = new DataView(h.buffer, h.byteOffset);
  const table = [];
  for (let i = 0; i < n; ++i) table.push([h[17 + 4 * i], h[18 + 4 * i], view.getInt16(19 + 4 * i, true)]);
  return table;
}

// {fps, preSkip, interpolation, audio: [{end, packet}], face: [{frame, time, intra, bits, plane}]}
export function readFacecastOgg(bytes) {
  const out = { fps: 25, preSkip: 0, interpolation: [], audio: [], face: [] };
  for (const s of readOggPackets(bytes).values()) {
    const head = new TextDecoder().decode(s.packets[0].data.subarray(0, 8));
    if (head === 'OpusHead') {
      out.preSkip = new DataView(s.packets[0].data.buffer, s.packets[0].data.byteOffset).getUint16(10, true);
      let pos = 0;
      for (const p of s.packets.slice(2)) {
        pos += opusPacketSamples(p.data);
        out.audio.push({ end: pos - out.preSkip, packet: p.data });
      }
    } else if (head === 'FBAHead\0') {
      const h = s.packets[0].data;
      const rate = h[9] + h[10] / 16;
      out.fps = h[11] & 1 ? (rate * 1000) / 1001 : rate;
      out.interpolation = fbaHeadInterpolation(h);
      const data = s.packets.slice(1);
      let frame = 0;
      data.forEach((p, k) => {
        const b = p.data;
        let step = b[0] >> 3, at = 1;
        const pad = b[0] & 7;
        if (step === 31) [step, at] = leb128(b, at);
        frame += step;
        let plane = b.subarray(at);
        let bits = plane.length * 8 - pad;
        if (k === data.length - 1) return;  // the tail: stuffing and the end code
        if (k === 0) {  // the fba_object start code (32 bits) in front of the first plane
          plane = plane.subarray(4);
          bits -= 32;
        }
        out.face.push({ frame, time: frameTime(frame, out.fps), intra: (plane[0] & 0x80) !== 0, bits, plane });
      });
    }
  }
  return out;
}
