// The facecast live protocol, version 1 (docs/protocol.md): message types and the 10-byte
// header of binary messages. Used by the viewer, the publisher and the tests (no DOM here).

export const SUBPROTOCOL = 'facecast.v1';
export const PROTOCOL_VERSION = 1;
export const CLOCK_RATE = 48000;  // the room clock: 48 kHz samples
export const HEADER_BYTES = 10;

export const MSG_AUDIO = 1;           // server -> viewer: one Opus packet
export const MSG_FACE = 2;            // server -> viewer: one fba_object_plane
export const MSG_PUBLISH_AUDIO = 16;  // publisher -> server: PCM or one Opus packet
export const FLAG_INTRA = 1;          // face messages: the plane is intra
export const FLAG_CATCH_UP = 2;       // face messages: from before we joined: decode, don't show

export const ROOM_NAME = /^[A-Za-z0-9_-]{1,64}$/;

// The WebSocket URL of a room on the server that served `location` (or the given base).
export function roomUrl(room, role, { token = '', base = globalThis.location } = {}) {
  if (!ROOM_NAME.test(room)) throw new Error(`bad room name "${room}": 1-64 of A-Z a-z 0-9 _ -`);
  const scheme = base.protocol === 'https:' ? 'wss:' : 'ws:';
  const q = new URLSearchParams({ role });
  if (token) q.set('token', token);
  return `${scheme}//${base.host}/room/${encodeURIComponent(room)}?${q}`;
}

// Splits a binary message into {type, flags, timestamp (Number, 48 kHz samples), payload}.
export function parseBinary(buffer) {
  const bytes = buffer instanceof Uint8Array ? buffer : new Uint8Array(buffer);
  if (bytes.length < HEADER_BYTES) throw new Error(`binary message of ${bytes.length} bytes: no header`);
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  return {
    type: bytes[0],
    flags: bytes[1],
    timestamp: Number(view.getBigInt64(2, true)),
    payload: bytes.subarray(HEADER_BYTES),
  };
}

export function makeBinary(type, flags, timestamp, payload) {
  const out = new Uint8Array(HEADER_BYTES + payload.byteLength);
  const view = new DataView(out.buffer);
  out[0] = type;
  out[1] = flags;
  view.setBigInt64(2, BigInt(Math.round(timestamp)), true);
  out.set(payload instanceof Uint8Array ? payload : new Uint8Array(payload), HEADER_BYTES);
  return out;
}

// A face payload: {frame, bits, plane (the bytes holding the bits)}.
export function parseFacePayload(payload) {
  if (payload.length < 8) throw new Error(`face payload of ${payload.length} bytes: no frame number and bit count`);
  const view = new DataView(payload.buffer, payload.byteOffset, payload.byteLength);
  const frame = view.getUint32(0, true);
  const bits = view.getUint32(4, true);
  const plane = payload.subarray(8);
  if (bits > plane.length * 8) throw new Error(`face payload says ${bits} bits but holds ${plane.length * 8}`);
  return { frame, bits, plane };
}

export function makeFacePayload(frame, bits, plane) {
  const out = new Uint8Array(8 + plane.length);
  const view = new DataView(out.buffer);
  view.setUint32(0, frame, true);
  view.setUint32(4, bits, true);
  out.set(plane, 8);
  return out;
}

// The duration in 48 kHz samples of an Opus packet, from its TOC byte (RFC 6716 section 3.1).
export function opusPacketSamples(packet) {
  if (!packet.length) return 0;
  const toc = packet[0];
  const config = toc >> 3;
  let frame;  // one frame, in 48 kHz samples
  if (config < 12) frame = [480, 960, 1920, 2880][config & 3];       // SILK
  else if (config < 16) frame = [480, 960][config & 1];              // hybrid
  else frame = [120, 240, 480, 960][config & 3];                     // CELT
  const code = toc & 3;
  let frames = 1;
  if (code === 1 || code === 2) frames = 2;
  else if (code === 3) frames = packet.length > 1 ? packet[1] & 0x3f : 0;
  return frame * frames;
}

// frame_time(n) = round(n * 48000 / fps)
export function frameTime(n, fps) {
  return Math.round((n * CLOCK_RATE) / fps);
}
