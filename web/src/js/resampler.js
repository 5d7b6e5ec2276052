// A streaming resampler (windowed sinc, any ratio) and float -> s16 conversion, for the
// publisher's microphone: the browser's rate (48 or 44.1 kHz) to 16 kHz. No DOM here: it runs
// in an AudioWorklet, on the main thread, and under node (the tests).
export class Resampler {
  constructor(inRate, outRate, { zeros = 16 } = {}) {
    this.inRate = inRate;
    this.outRate = outRate;
    this.step = inRate / outRate;                  // input samples per output sample
    this.fn = (0.45 * Math.min(inRate, outRate)) / inRate;  // cut-off, cycles per input sample
    this.half = Math.ceil(zeros / (2 * this.fn));  // kernel half width, input samples
    this.buf = new Float32Array(0);                // input not yet consumed, from bufStart
    this.bufStart = 0;                             // absolute index of buf[0]
    this.t = 0;                                    // absolute input position of the next output
    this.passthrough = inRate === outRate;
  }

  #kernel(d) {
    if (d <= -this.half || d >= this.half) return 0;
    const x = 2 * this.fn * d;
    const sinc = x === 0 ? 1 : Math.sin(Math.PI * x) / (Math.PI * x);
    const w = 0.5 * (1 + Math.cos((Math.PI * d) / this.half));
    return 2 * this.fn * sinc * w;
  }

  // Feeds input samples; returns the output samples they complete (Float32Array).
  process(input) {
    if (this.passthrough) return Float32Array.from(input);
    const joined = new Float32Array(this.buf.length + input.length);
    joined.set(this.buf);
    joined.set(input, this.buf.length);
    this.buf = joined;
    const end = this.bufStart + this.buf.length;   // first absolute index not yet received
    const out = [];
    // the first output at t = 0 needs nothing before 0: history before the start is silence
    while (Math.floor(this.t) + this.half < end) {
      const c = Math.floor(this.t);
      let acc = 0;
      for (let j = c - this.half + 1; j <= c + this.half; ++j) {
        const k = j - this.bufStart;
        if (k < 0 || k >= this.buf.length) continue;
        acc += this.buf[k] * this.#kernel(this.t - j);
      }
      out.push(acc);
      this.t += this.step;
    }
    // keep what the next outputs still need
    const keepFrom = Math.max(this.bufStart, Math.floor(this.t) - this.half);
    if (keepFrom > this.bufStart) {
      this.buf = this.buf.slice(keepFrom - this.bufStart);
      this.bufStart = keepFrom;
    }
    return Float32Array.from(out);
  }
}

export function toS16(samples) {
  const out = new Int16Array(samples.length);
  for (let i = 0; i < samples.length; ++i) {
    const s = Math.max(-1, Math.min(1, samples[i]));
    out[i] = s < 0 ? Math.round(s * 32768) : Math.round(s * 32767);
  }
  return out;
}

// Collects output samples into chunks of `size` (s16), with the RMS level of each.
export class Chunker {
  constructor(size) {
    this.size = size;
    this.pending = new Int16Array(size);
    this.fill = 0;
    this.sumSquares = 0;
  }

  push(samples, emit) {
    const s16 = toS16(samples);
    for (let i = 0; i < s16.length; ++i) {
      this.pending[this.fill++] = s16[i];
      this.sumSquares += samples[i] * samples[i];
      if (this.fill === this.size) {
        emit(this.pending, Math.sqrt(this.sumSquares / this.size));
        this.pending = new Int16Array(this.size);
        this.fill = 0;
        this.sumSquares = 0;
      }
    }
  }

  // What is left (a partial chunk), or null.
  flush(emit) {
    if (!this.fill) return;
    emit(this.pending.slice(0, this.fill), Math.sqrt(this.sumSquares / this.fill));
    this.fill = 0;
    this.sumSquares = 0;
  }
}
