// The live microphone (called from Rust, web/src/live_view.rs): stereo getUserMedia with
// echo cancellation, noise suppression and auto gain OFF (they destroy binaural cues), an
// AudioWorklet that hands over blocks of both ears' samples (~20 ms), and a stop function.
// Audio stays in this page: the blocks go to the analysis worker, nowhere else.

export async function start_mic(onChunk, onError) {
  if (!navigator.mediaDevices || !navigator.mediaDevices.getUserMedia) {
    throw new Error("this browser gives no microphone access here (it needs https or localhost)");
  }
  let stream;
  try {
    stream = await navigator.mediaDevices.getUserMedia({
      audio: { channelCount: { ideal: 2 }, echoCancellation: false, noiseSuppression: false, autoGainControl: false },
      video: false,
    });
  } catch (e) {
    const why = e && e.name === "NotAllowedError" ? "microphone permission was denied"
      : e && e.name === "NotFoundError" ? "no microphone was found" : `the microphone could not be opened (${e})`;
    throw new Error(why);
  }
  const ctx = new AudioContext();
  await ctx.audioWorklet.addModule("./mic-worklet.js");
  const src = ctx.createMediaStreamSource(stream);
  const node = new AudioWorkletNode(ctx, "biseld-tap", { numberOfInputs: 1, numberOfOutputs: 1, channelCountMode: "max" });
  node.port.onmessage = (ev) => {
    const m = ev.data;
    if (m.mono) onError("the microphone delivers one channel: binaural analysis needs a two-channel (left/right) input such as a binaural headset or dummy head");
    else onChunk(m.left, m.right, performance.now());
  };
  src.connect(node);
  // Pulled by the graph through a muted gain (nodes that reach no destination may be idle).
  const mute = ctx.createGain();
  mute.gain.value = 0;
  node.connect(mute).connect(ctx.destination);
  if (ctx.state === "suspended") await ctx.resume();
  const track = stream.getAudioTracks()[0];
  const settings = track && track.getSettings ? track.getSettings() : {};
  return {
    rate: ctx.sampleRate,
    channels: settings.channelCount ?? 2,
    label: track ? track.label : "",
    stop: () => { try { src.disconnect(); node.port.close(); stream.getTracks().forEach((t) => t.stop()); ctx.close(); } catch (_) { /* already closed */ } },
  };
}
