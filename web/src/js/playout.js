// Playout on the room's 48 kHz clock: Opus audio through WebCodecs and Web Audio, and the face
// frames sampled at the audio's playback time.
//
// The room clock maps onto a local timeline (the AudioContext's time when audio plays, else
// performance.now()) as   local = base + clock / 48000.   The base is chosen when the first
// media of an epoch (a publisher's session) arrives: it plays `jitter` seconds later. Audio
// packets are scheduled at their clock times, so the face frame shown at any moment is the one
// whose clock time is the audio being heard (the protocol's sync rule: audio sample s and face
// frame n meet when s = frame_time(n)).
import { CLOCK_RATE, opusPacketSamples } from './protocol.js';

// Decoded face frames of one epoch, by clock time, sampled with linear interpolation between
// the two frames around a time (held before the first and after the last), as
// player::FaceAnimation does. Old frames are dropped as the playout passes them.
export class FaceTimeline {
  constructor(size = 69) {
    this.size = size;
    this.times = [];
    this.values = [];
    this.endTime = Infinity;  // after this clock time the face is at rest (publisher gone)
  }

  clear() {
    this.times = [];
    this.values = [];
    this.endTime = Infinity;
  }

  get length() {
    return this.times.length;
  }

  add(time, values) {
    const n = this.times.length;
    if (n && time <= this.times[n - 1]) {
      // a repeated or earlier time (a restarted stream): keep the timeline ordered
      while (this.times.length && this.times[this.times.length - 1] >= time) {
        this.times.pop();
        this.values.pop();
      }
    }
    this.times.push(time);
    this.values.push(values);
    if (this.times.length > 3000) {  // 2 minutes at 25 fps: the playout is far behind
      this.times.splice(0, 1000);
      this.values.splice(0, 1000);
    }
  }

  // The values at a clock time, or null if the timeline is empty. Frames before time - keep
  // are dropped.
  sample(time, out = new Float32Array(this.size)) {
    const t = this.times, n = t.length;
    if (!n || time >= this.endTime) return null;
    // drop what was passed (keep one frame before the time for interpolation)
    let drop = 0;
    while (drop + 1 < n && t[drop + 1] <= time) ++drop;
    if (drop > 0) {
      this.times.splice(0, drop);
      this.values.splice(0, drop);
    }
    const v = this.values;
    if (time <= this.times[0] || this.times.length === 1) {
      out.set(v[0]);
      return out;
    }
    const t0 = this.times[0], t1 = this.times[1];
    const a = (time - t0) / (t1 - t0);
    const v0 = v[0], v1 = v[1];
    for (let i = 0; i < out.length; ++i) out[i] = v0[i] + (v1[i] - v0[i]) * a;
    return out;
  }
}

// Audio: decodes Opus packets (WebCodecs AudioDecoder, 48 kHz mono) and schedules them on an
// AudioContext at their clock times. Also the playout clock for the face.
export class Playout {
  constructor({ jitter = 0.3, onStatus = () => {} } = {}) {
    this.jitter = jitter;
    this.onStatus = onStatus;
    this.ctx = null;
    this.decoder = null;
    this.audioSupported = typeof AudioDecoder === 'function' && typeof AudioContext === 'function';
    this.base = null;            // local timeline second of clock 0, for this epoch
    this.baseOnAudio = false;    // the base is on the AudioContext's time (else performance.now)
    this.epoch = 0;
    this.stats = { packets: 0, decoded: 0, scheduled: 0, late: 0, rebased: 0, samplesScheduled: 0, decodeErrors: 0 };
    this.lastScheduledEnd = -Infinity;  // clock time where the scheduled audio ends
    this.gain = null;
    this.sources = new Set();
  }

  // Creates the AudioContext (call from a user gesture where autoplay needs one).
  async startAudio() {
    if (!this.audioSupported) return false;
    if (!this.ctx) {
      try {
        this.ctx = new AudioContext({ sampleRate: CLOCK_RATE, latencyHint: 'interactive' });
      } catch {
        this.ctx = new AudioContext({ latencyHint: 'interactive' });  // the browser resamples
      }
      this.gain = this.ctx.createGain();
      this.gain.connect(this.ctx.destination);
      // what is being played, for the level meter and the A/V trace
      this.analyser = this.ctx.createAnalyser();
      this.analyser.fftSize = 2048;
      this.gain.connect(this.analyser);
      this.analyserBuffer = new Float32Array(this.analyser.fftSize);
      this.ctx.onstatechange = () => this.onStatus();
    }
    if (this.ctx.state === 'suspended') {
      try {
        await Promise.race([this.ctx.resume(), new Promise((r) => setTimeout(r, 300))]);
      } catch {
        /* stays suspended until a gesture */
      }
    }
    if (!this.decoder) this.#makeDecoder();
    return this.audioRunning;
  }

  get audioRunning() {
    return !!(this.ctx && this.ctx.state === 'running');
  }

  #makeDecoder() {
    const epoch = this.epoch;
    this.decoder = new AudioDecoder({
      output: (data) => this.#onDecoded(data, epoch),
      error: (e) => {
        this.stats.decodeErrors++;
        this.lastError = `audio decoder: ${e.message || e}`;
        this.decoder = null;  // a new one is made with the next packet
        this.onStatus();
      },
    });
    this.decoder.configure({ codec: 'opus', sampleRate: CLOCK_RATE, numberOfChannels: 1 });
  }

  // Local timeline now, in seconds: the AudioContext's output time when audio runs.
  #local() {
    if (this.baseOnAudio && this.ctx) {
      if (this.ctx.getOutputTimestamp) {
        const ts = this.ctx.getOutputTimestamp();
        if (ts.contextTime > 0) {
          // contextTime was at the speaker at performanceTime; advance it to now
          const ahead = (performance.now() - ts.performanceTime) / 1000;
          return ts.contextTime + Math.max(0, Math.min(ahead, 0.2));
        }
      }
      return this.ctx.currentTime - (this.ctx.baseLatency || 0);
    }
    return performance.now() / 1000;
  }

  // A new publisher session (the clock restarted), or a skip: media from now on get a new base.
  newEpoch() {
    this.epoch++;
    this.base = null;
    this.lastScheduledEnd = -Infinity;
    if (this.decoder) {
      try {
        this.decoder.close();
      } catch {
        /* already closed */
      }
      this.decoder = null;
    }
  }

  // Stops whatever is scheduled (the viewer left, or a skip).
  stopAudio() {
    for (const s of this.sources) {
      try {
        s.stop();
      } catch {
        /* not started */
      }
    }
    this.sources.clear();
  }

  // Sets the base, if not set, so that clock time `clock` plays `jitter` seconds from now.
  ensureBase(clock) {
    if (this.base !== null) return;
    this.baseOnAudio = this.audioRunning;
    this.base = this.#local() + this.jitter - clock / CLOCK_RATE;
  }

  // The clock time being played now (48 kHz samples), or null before any media.
  position() {
    if (this.base === null) return null;
    if (this.baseOnAudio && !this.audioRunning) {
      // the context was suspended under us: carry on on the wall clock
      const c = (this.#local() - this.base) * CLOCK_RATE;
      this.baseOnAudio = false;
      this.base = performance.now() / 1000 - c / CLOCK_RATE;
    } else if (!this.baseOnAudio && this.audioRunning && this.lastScheduledEnd === -Infinity) {
      // audio came up (a user gesture) and nothing is scheduled yet: move onto its time
      const c = (this.#local() - this.base) * CLOCK_RATE;
      this.baseOnAudio = true;
      this.base = this.#local() - c / CLOCK_RATE;
    }
    return (this.#local() - this.base) * CLOCK_RATE;
  }

  // The level (RMS) of the last 20 ms of audio that went out, and their clock time; null
  // unless audio plays.
  audioLevel() {
    if (!this.analyser || !this.baseOnAudio || this.base === null || !this.audioRunning) return null;
    this.analyser.getFloatTimeDomainData(this.analyserBuffer);
    const n = 960, b = this.analyserBuffer;
    let e = 0;
    for (let i = b.length - n; i < b.length; ++i) e += b[i] * b[i];
    return { clock: (this.ctx.currentTime - this.base) * CLOCK_RATE - n / 2, rms: Math.sqrt(e / n) };
  }

  // One audio message: `end` is the clock time at the end of the packet's audio.
  pushAudio(end, packet) {
    this.stats.packets++;
    const samples = opusPacketSamples(packet);
    const start = end - samples;
    this.ensureBase(start);
    if (!this.audioRunning || !samples) return;
    if (!this.decoder || this.decoder.state === 'closed') this.#makeDecoder();
    this.decoder.decode(new EncodedAudioChunk({ type: 'key', timestamp: Math.round((start * 1e6) / CLOCK_RATE), data: packet }));
  }

  #onDecoded(data, epoch) {
    try {
      if (epoch !== this.epoch || !this.ctx || this.base === null || !this.baseOnAudio) return;
      this.stats.decoded++;
      const frames = data.numberOfFrames;
      let start = Math.round((data.timestamp * CLOCK_RATE) / 1e6);
      const pcm = new Float32Array(frames);
      data.copyTo(pcm, { planeIndex: 0, format: 'f32-planar' });
      let offset = 0;
      // the stream's first pre_skip samples lie before clock 0: not played
      if (start < 0) offset = Math.min(frames, -start);
      // overlapping what was scheduled already: skip the overlap
      if (start + offset < this.lastScheduledEnd) offset = Math.min(frames, Math.max(offset, this.lastScheduledEnd - start));
      if (offset >= frames) return;
      let when = this.base + (start + offset) / CLOCK_RATE;
      const now = this.ctx.currentTime;
      if (when < now + 0.01) {
        // late: the network or the decoder fell behind. Shift the clock so that this packet
        // plays a jitter's time from now (the face follows, since it reads the same clock).
        this.stats.late++;
        if (now + 0.01 - when > 0.05) {
          this.base += now + this.jitter - when;
          this.stats.rebased++;
          when = this.base + (start + offset) / CLOCK_RATE;
        } else {
          when = now + 0.01;
        }
      }
      const buffer = this.ctx.createBuffer(1, frames - offset, data.sampleRate || CLOCK_RATE);
      buffer.copyToChannel(offset ? pcm.subarray(offset) : pcm, 0);
      const src = this.ctx.createBufferSource();
      src.buffer = buffer;
      src.connect(this.gain);
      src.onended = () => this.sources.delete(src);
      this.sources.add(src);
      src.start(when);
      this.stats.scheduled++;
      this.stats.samplesScheduled += frames - offset;
      this.lastScheduledEnd = Math.max(this.lastScheduledEnd, start + frames);
    } finally {
      data.close();
    }
  }
}
