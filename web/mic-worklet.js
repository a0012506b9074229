// AudioWorklet processor: collects ~20 ms of both input channels and posts them to the page
// (transferred, not copied). A one-channel input is reported once, never faked as stereo.
class BiseldTap extends AudioWorkletProcessor {
  constructor() {
    super();
    this.block = Math.max(128, Math.round(sampleRate * 0.02));
    this.l = new Float32Array(this.block);
    this.r = new Float32Array(this.block);
    this.n = 0;
    this.monoReported = false;
  }

  process(inputs) {
    const input = inputs[0];
    if (!input || input.length === 0) return true;
    if (input.length < 2) {
      if (!this.monoReported) { this.port.postMessage({ mono: true }); this.monoReported = true; }
      return true;
    }
    const L = input[0], R = input[1];
    let i = 0;
    while (i < L.length) {
      const take = Math.min(L.length - i, this.block - this.n);
      this.l.set(L.subarray(i, i + take), this.n);
      this.r.set(R.subarray(i, i + take), this.n);
      this.n += take;
      i += take;
      if (this.n === this.block) {
        this.port.postMessage({ left: this.l, right: this.r }, [this.l.buffer, this.r.buffer]);
        this.l = new Float32Array(this.block);
        this.r = new Float32Array(this.block);
        this.n = 0;
      }
    }
    return true;
  }
}

registerProcessor("biseld-tap", BiseldTap);
