// Forcing WebGPU in real Chromium: headless Chromium here has only SwiftShader (a software
// adapter), which `auto` leaves to the CPU. Forced, the analysis worker starts the WebGPU
// worker (web/gpu: burn's WebGPU device and the model on it), checks a warm-up window against
// its own CPU, and analyses a file with the network on WebGPU; the events equal the CPU's.
// Kept to one 5-s window (the first 4 s of a demo clip, where the shipped model detects
// events, so the comparison is not vacuous): SwiftShader is slow.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { readFile } from "node:fs/promises";
import { join } from "node:path";
import { serve, launch, openApp, chooseBackend, firstSeconds, analysed, ROOT, ARTIFACTS } from "./harness.mjs";

let server, context, page;

before(async () => {
  server = await serve();
  context = await launch();
  page = await openApp(context, server.url);
});

after(async () => {
  await context?.close();
  await server?.close();
});

const DONE = '[data-testid="analysis-status"][data-state="done"]';

/** Uploads `bytes` (under a new name each time, so the page sees a new file) and waits for
 * the analysis of that name to finish. */
let uploads = 0;
async function analyse(bytes) {
  const name = `clip_${++uploads}.wav`;
  await page.setInputFiles('[data-testid="upload"]', { name, mimeType: "audio/wav", buffer: bytes });
  await analysed(page, name, 240000);
  const events = await page.$$eval('[data-testid="event"]', (rows) => rows.map((r) => ({
    cls: Number(r.dataset.class), start: Number(r.dataset.start), end: Number(r.dataset.end),
    az: Number(r.dataset.azimuth), el: Number(r.dataset.elevation),
  })));
  return { events, ranOn: await page.getAttribute('[data-testid="timing"]', "data-backend") };
}

test("forced webgpu runs the network on WebGPU (SwiftShader) and finds the CPU's events", { timeout: 600000 }, async () => {
  const clip = firstSeconds(await readFile(join(ROOT, "public/demo/demo_test_h_00000.wav")), 4);
  await chooseBackend(page, "cpu", "as chosen");
  const cpu = await analyse(clip);
  assert.equal(cpu.ranOn, "cpu");
  assert.ok(cpu.events.length > 0, "the CPU finds events in the clip, so the comparison means something");
  assert.deepEqual(server.requests.filter((u) => /gpu_worker/.test(u)), [], "no WebGPU code is fetched before WebGPU is chosen");

  const t0 = Date.now();
  const { name, note } = await chooseBackend(page, "webgpu", "Warm-up window|could not be used", { timeout: 300000 });
  const switchMs = Date.now() - t0;
  assert.equal(name, "webgpu", note);
  assert.match(note, /WebGPU on .*software adapter/i);
  assert.match(note, /Warm-up window: \d+ ms/);
  assert.ok(server.requests.some((u) => /gpu_worker_bg\.wasm/.test(u)), "the WebGPU worker was loaded for it");
  assert.equal(await page.getAttribute('[data-testid="analysis-status"]', "data-state"), "done", "the warm-up window is no analysis of the page's");

  const t1 = Date.now();
  const gpu = await analyse(clip);
  console.log(`webgpu (SwiftShader): switch + warm-up ${switchMs} ms, 4-s clip ${Date.now() - t1} ms, ${gpu.events.length} events (cpu ${cpu.events.length}); ${note}`);
  assert.equal(gpu.ranOn, "webgpu", "the analysis ran on WebGPU, not a silent CPU fallback");
  assert.equal(gpu.events.length, cpu.events.length, JSON.stringify({ cpu: cpu.events, gpu: gpu.events }));
  gpu.events.forEach((e, i) => {
    const c = cpu.events[i];
    assert.deepEqual([e.cls, e.start, e.end], [c.cls, c.start, c.end]);
    assert.ok(Math.abs(e.az - c.az) < 0.5 && Math.abs(e.el - c.el) < 0.5, JSON.stringify({ e, c }));
  });
  await page.screenshot({ path: join(ARTIFACTS, "webgpu_forced.png"), fullPage: true });
});
