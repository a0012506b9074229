// A WebGPU worker that answers wrongly: the analysis worker must refuse it after the warm-up
// check, say why, stay on the CPU, end that worker, and not start another one for the rest
// of the page's life (a later choice of `webgpu` gives the kept reason at once). The WebGPU
// worker is replaced by a stand-in script served under its URL that speaks the protocol of
// web/gpu/src/main.rs (`biseld_web::protocol::{ToGpu, FromGpu}`) but returns 2.0 for every output (tanh outputs lie in [-1, 1]). Runs no
// network on SwiftShader, so it takes seconds.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { join } from "node:path";
import { serve, launch, openApp, chooseBackend, ARTIFACTS } from "./harness.mjs";

const STAND_IN = `
// Envelopes as biseld_web::protocol writes them: {msg: JSON, ...binary parts}.
const send = (m, parts = {}, transfer = []) => self.postMessage({ msg: JSON.stringify(m), ...parts }, transfer);
self.onmessage = (ev) => {
  const m = JSON.parse(ev.data.msg);
  if (m.kind === "load") { send({ kind: "loaded", id: m.id, ms: 1 }); return; }
  if (m.kind === "infer") {
    const frames = ev.data.features.length / (8 * 64);
    const outputs = new Float32Array(Math.ceil(frames / 5) * 36).fill(2.0);
    send({ kind: "outputs", id: m.id }, { outputs }, [outputs.buffer]);
    return;
  }
  send({ kind: "error", id: m.id, message: "unknown" });
};
self.postMessage({ kind: "started" });
`;

let server, context, page;

before(async () => {
  server = await serve({ replace: { "/gpu_worker_loader.js": STAND_IN } });
  context = await launch();
  page = await openApp(context, server.url);
});

after(async () => {
  await context?.close();
  await server?.close();
});

test("a WebGPU worker with wrong outputs is refused, ended and not started again", { timeout: 180000 }, async () => {
  const first = await chooseBackend(page, "webgpu", "could not be used");
  assert.equal(first.name, "cpu");
  assert.match(first.note, /WebGPU could not be used \(.*warm-up.*\): analysing on the CPU/i);
  const loads = () => server.requests.filter((u) => /gpu_worker_loader\.js/.test(u)).length;
  assert.equal(loads(), 1, "the stand-in WebGPU worker was started once");

  await chooseBackend(page, "cpu", "as chosen");
  const again = await chooseBackend(page, "webgpu", "failed earlier on this page");
  assert.equal(again.name, "cpu");
  assert.match(again.note, /WebGPU could not be used \(it failed earlier on this page; reload the page to try again: .*warm-up/i, "the first reason is kept and given");
  assert.equal(loads(), 1, "no second WebGPU worker is started after a failure");
  await page.screenshot({ path: join(ARTIFACTS, "webgpu_refused.png"), fullPage: true });
});
