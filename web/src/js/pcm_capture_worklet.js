// AudioWorklet processor "pcm-capture": the microphone at the context's rate -> mono s16 at
// processorOptions.outRate (16 kHz), posted to the page in chunks of processorOptions.chunk
// samples ({pcm: Int16Array, level: RMS 0..1}). A "flush" message posts what is left.
import { Chunker, Resampler } from './resampler.js';

class PcmCapture extends AudioWorkletProcessor {
  constructor(options) {
    super();
    const o = (options && options.processorOptions) || {};
    this.resampler = new Resampler(sampleRate, o.outRate || 16000);
    this.chunker = new Chunker(o.chunk || 1600);
    this.port.onmessage = (e) => {
      if (e.data === 'flush') this.chunker.flush((pcm, level) => this.#post(pcm, level));
    };
  }

  #post(pcm, level) {
    this.port.postMessage({ pcm, level }, [pcm.buffer]);
  }

  process(inputs) {
    const input = inputs[0];
    if (input && input.length) {
      let mono = input[0];
      if (input.length > 1) {
        mono = new Float32Array(input[0].length);
        for (const ch of input) for (let i = 0; i < mono.length; ++i) mono[i] += ch[i] / input.length;
      }
      this.chunker.push(this.resampler.process(mono), (pcm, level) => this.#post(pcm, level));
    }
    return true;
  }
}

registerProcessor('pcm-capture', PcmCapture);
