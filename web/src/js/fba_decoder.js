// The MPEG-4 FBA decoder of codec/ compiled to WebAssembly (web/wasm/fba_decoder_wasm.cpp),
// behind a small class. Works in browsers, workers and node (no DOM here).
import createFbaDecoderModule from './fba_decoder_wasm.js';

export const NUM_FAPS = 68;
// Indices into the flat frame of fc_frame() (see the layout in fba_decoder_wasm.cpp).
const F_NUMBER = 0, F_FLAGS = 1, F_SKIP = 2, F_QUANT = 3, F_MASK = 4, F_VISEME = 7, F_EXPR = 11,
  F_RATE = 17, F_TIME = 20, F_FILLED = 23, F_VALUES = 24, F_BITS = 93;

let modulePromise = null;

// The WebAssembly module, instantiated once.
export function loadFbaModule() {
  if (!modulePromise) modulePromise = createFbaDecoderModule();
  return modulePromise;
}

export class FbaError extends Error {}

export class FbaDecoder {
  // expectStartCode: the input is a whole fba_object stream (files) rather than the raw planes
  // of the live protocol. fillSymmetric: copy present FAPs into their absent mirror images.
  constructor(module, { expectStartCode = false, strictMarkers = true, fillSymmetric = true } = {}) {
    this.m = module;
    this.fillSymmetric = fillSymmetric;
    this.ptr = module._fc_decoder_create(expectStartCode ? 1 : 0, strictMarkers ? 1 : 0);
    if (!this.ptr) throw new FbaError('cannot create an FBA decoder (out of memory)');
    this.frameInts = module._fc_frame_ints();
  }

  static async create(options) {
    return new FbaDecoder(await loadFbaModule(), options);
  }

  destroy() {
    if (this.ptr) this.m._fc_decoder_destroy(this.ptr);
    this.ptr = 0;
  }

  get error() {
    return this.ptr ? this.m.UTF8ToString(this.m._fc_error(this.ptr)) : 'destroyed';
  }

  get fps() {
    return this.ptr ? this.m._fc_fps(this.ptr) : 0;
  }

  get ended() {
    return !!(this.ptr && this.m._fc_ended(this.ptr));
  }

  #copyIn(bytes) {
    if (!this.ptr) throw new FbaError('the decoder was destroyed');
    const at = this.m._fc_input(this.ptr, Math.max(1, bytes.length));
    if (!at) throw new FbaError('out of memory');
    this.m.HEAPU8.set(bytes, at);  // HEAPU8 is re-read: memory may have grown
    return at;
  }

  #check(rc) {
    if (rc < 0) throw new FbaError(this.error);
    return rc;
  }

  // Appends stream bytes in any pieces (files).
  push(bytes) {
    this.#copyIn(bytes);
    this.#check(this.m._fc_push(this.ptr, bytes.length));
  }

  // Appends one or more whole planes: `bits` bits of `bytes`, most significant first (the
  // payload of a live face message after its frame number and bit count).
  pushPlane(bytes, bits) {
    if (bits > bytes.length * 8) throw new FbaError(`${bits} bits in ${bytes.length} bytes`);
    this.#copyIn(bytes);
    this.#check(this.m._fc_push_plane(this.ptr, bits));
  }

  // The stream's interpolation table, as the live hello's "interpolation" gives it:
  // [[derived, source, scale_q10], ...] (codec::FapInterpolation). next() derives the FAPs it
  // names when it fills (fillSymmetric). [] or null clears it. Throws FbaError for a bad table
  // (the decoder is then failed, as after any error: make a new one).
  setInterpolation(table) {
    const entries = table || [];
    if (!Array.isArray(entries)) throw new FbaError('the interpolation table must be an array');
    const flat = new Int32Array(entries.length * 3);
    entries.forEach((e, i) => {
      if (!Array.isArray(e) || e.length !== 3 || !e.every(Number.isInteger))
        throw new FbaError(`interpolation table entry ${i}: expected [derived, source, scale_q10]`);
      flat.set(e, i * 3);
    });
    const at = this.#copyIn(new Uint8Array(flat.buffer));
    this.#check(this.m._fc_set_interpolation(this.ptr, at, entries.length));
  }

  finish() {
    this.#check(this.m._fc_finish(this.ptr));
  }

  // The next decoded frame, or null if more input is needed. Throws FbaError.
  next() {
    if (!this.ptr) throw new FbaError('the decoder was destroyed');
    if (this.#check(this.m._fc_next(this.ptr, this.fillSymmetric ? 1 : 0)) === 0) return null;
    const base = this.m._fc_frame(this.ptr) >> 2;
    const f = this.m.HEAP32.subarray(base, base + this.frameInts);
    const mask = new Uint8Array(NUM_FAPS + 1);
    for (let n = 1; n <= NUM_FAPS; ++n) mask[n] = (f[F_MASK + (n >> 5)] >>> (n & 31)) & 1;
    const flags = f[F_FLAGS];
    return {
      number: f[F_NUMBER],
      intra: (flags & 1) !== 0,
      skipAfter: f[F_SKIP],
      fapQuant: f[F_QUANT],
      mask,                                                  // mask[n] = 1 if FAP n is present
      values: Int32Array.from(f.subarray(F_VALUES, F_VALUES + NUM_FAPS + 1)),  // by FAP number
      viseme: { select1: f[F_VISEME], select2: f[F_VISEME + 1], blend: f[F_VISEME + 2], define: !!f[F_VISEME + 3] },
      expression: {
        select1: f[F_EXPR], intensity1: f[F_EXPR + 1], select2: f[F_EXPR + 2], intensity2: f[F_EXPR + 3],
        initFace: !!f[F_EXPR + 4], define: !!f[F_EXPR + 5],
      },
      frameRate: flags & 2 ? { rate: f[F_RATE], sixteenths: f[F_RATE + 1], frequencyOffset: !!f[F_RATE + 2] } : null,
      timeCode: flags & 4 ? { hours: f[F_TIME], minutes: f[F_TIME + 1], seconds: f[F_TIME + 2] } : null,
      symmetricFilled: f[F_FILLED],
      bitOffset: f[F_BITS],   // where the plane starts in the stream (bits)
      bitCount: f[F_BITS + 1],
    };
  }
}
