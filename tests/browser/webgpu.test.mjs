// Forcing WebGPU in real Chromium: headless Chromium here has only SwiftShader (a software
// adapter), which `auto` leaves to the CPU. Forced, the worker starts burn's WebGPU device,
// checks a warm-up window against the CPU, and analyses a file with the network on WebGPU;
// the events equal the CPU's. Kept to the 1-s golden clip: SwiftShader is slow.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { readFile } from "node:fs/promises";
import { join } from "node:path";
import { serve, launch, openApp, ROOT, ARTIFACTS } from "./harness.mjs";

let server, context, page;

before(async () => {
  if (!process.env.BISELD_WEBGPU) return;
  server = await serve();
  context = await launch();
  page = await openApp(context, server.url);
});

after(async () => {
  await context?.close();
  await server?.close();
});

const DONE = '[data-testid="analysis-status"][data-state="done"]';

/** Uploads `file` (under a new name each time, so the page sees a new file) and waits for
 * the analysis of that name to finish. */
let uploads = 0;
async function analyse(file) {
  const name = `golden_${++uploads}.wav`;
  await page.setInputFiles('[data-testid="upload"]', { name, mimeType: "audio/wav", buffer: await readFile(file) });
  await page.waitForFunction((n) => {
    const s = document.querySelector('[data-testid="analysis-status"]');
    return s?.dataset.state === "done" && s.textContent.includes(n);
  }, name, { timeout: 240000 });
  const events = await page.$$eval('[data-testid="event"]', (rows) => rows.map((r) => ({
    cls: Number(r.dataset.class), start: Number(r.dataset.start), end: Number(r.dataset.end),
    az: Number(r.dataset.azimuth), el: Number(r.dataset.elevation),
  })));
  return { events, ranOn: await page.getAttribute('[data-testid="timing"]', "data-backend") };
}

// Only for a WebGPU build (RUSTFLAGS='--cfg biseld_webgpu -C target-feature=+simd128' trunk
// build; off by default, web/Cargo.toml): BISELD_WEBGPU=1 runs it.
test("forced webgpu runs the network on WebGPU (SwiftShader) and finds the CPU's events", { timeout: 600000, skip: !process.env.BISELD_WEBGPU }, async () => {
  const golden = join(ROOT, "tests/data/golden.wav");
  await page.selectOption('[data-testid="backend-select"]', "cpu");
  await page.waitForFunction(() => /as chosen/.test(document.querySelector('[data-testid="backend-note"]')?.textContent ?? ""));
  const cpu = await analyse(golden);
  assert.equal(cpu.ranOn, "cpu");

  const t0 = Date.now();
  await page.selectOption('[data-testid="backend-select"]', "webgpu");
  await page.waitForFunction(() => {
    const b = document.querySelector('[data-testid="backend"]');
    return b?.textContent.trim() === "webgpu" && b.dataset.pending === "false";
  }, null, { timeout: 300000 });
  const switchMs = Date.now() - t0;
  const note = await page.textContent('[data-testid="backend-note"]');
  assert.match(note, /WebGPU on .*software adapter/i);
  assert.match(note, /Warm-up window: \d+ ms/);

  const t1 = Date.now();
  const gpu = await analyse(golden);
  console.log(`webgpu (SwiftShader): switch + warm-up ${switchMs} ms, golden clip ${Date.now() - t1} ms, ${gpu.events.length} events (cpu ${cpu.events.length}); ${note}`);
  assert.equal(gpu.ranOn, "webgpu", "the analysis ran on WebGPU, not a silent CPU fallback");
  assert.equal(gpu.events.length, cpu.events.length, JSON.stringify({ cpu: cpu.events, gpu: gpu.events }));
  gpu.events.forEach((e, i) => {
    const c = cpu.events[i];
    assert.deepEqual([e.cls, e.start, e.end], [c.cls, c.start, c.end]);
    assert.ok(Math.abs(e.az - c.az) < 0.5 && Math.abs(e.el - c.el) < 0.5, JSON.stringify({ e, c }));
  });
  await page.screenshot({ path: join(ARTIFACTS, "webgpu_forced.png"), fullPage: true });
});
