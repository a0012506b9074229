// The operator view on the fake microphone (a binaural demo clip, looped by Chromium): the
// sphere and the event log run, alert classes can be chosen, and memory stays flat.
// BISELD_SOAK_S sets how long the memory check runs: scripts/test.sh (and so CI) runs 120 s (600 s before a release),
// a bare `node --test` 120 s; the 2-hour figures in docs/RELIABILITY.md: BISELD_SOAK_S=7200.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { writeFile } from "node:fs/promises";
import { join } from "node:path";
import { serve, launch, openApp, ROOT, ARTIFACTS } from "./harness.mjs";

const CLIP = join(ROOT, "public/demo/demo_test_00000.wav");
const SOAK_S = Number(process.env.BISELD_SOAK_S ?? 120);
let server, context, page;

before(async () => {
  server = await serve();
  context = await launch([
    "--use-fake-ui-for-media-stream", "--use-fake-device-for-media-stream", `--use-file-for-fake-audio-capture=${CLIP}`,
    "--autoplay-policy=no-user-gesture-required", "--enable-precise-memory-info", "--js-flags=--expose-gc",
  ]);
  page = await openApp(context, server.url);
});

after(async () => {
  await context?.close();
  await server?.close();
});

const op = '[data-testid="operator"]';

async function sample() {
  await page.evaluate(() => globalThis.gc?.());
  return page.$eval(op, (el) => ({
    heap: Number(el.dataset.heapBytes), app: Number(el.dataset.appWasmBytes), worker: Number(el.dataset.workerWasmBytes),
    log: Number(el.dataset.logEntries), alerts: Number(el.dataset.alerts),
  }));
}

test(`the operator view runs on the live input for ${SOAK_S} s with flat memory`, { timeout: (SOAK_S + 120) * 1000 }, async () => {
  await page.click('[data-testid="operator-open"]');
  await page.waitForSelector(op);
  // Alert on every class, so the demo clip's events raise alerts whatever the model finds.
  for (let c = 0; c < 12; c++) await page.check(`[data-testid="alert-class-${c}"]`);
  await page.click('[data-testid="operator-mic"]');
  await page.waitForSelector('[data-testid="operator-mic"][data-state="on"]', { timeout: 30000 });
  await page.waitForFunction((s) => Number(document.querySelector(s).dataset.workerWasmBytes) > 0, op, { timeout: 30000 });
  const samples = [];
  const t0 = Date.now();
  while (Date.now() - t0 < SOAK_S * 1000) {
    await page.waitForTimeout(Math.min(10000, SOAK_S * 1000 / 12));
    samples.push({ t: (Date.now() - t0) / 1000, ...(await sample()) });
    // Written after every sample, so a long manual run that is cut short keeps its figures.
    await writeFile(join(ARTIFACTS, "operator_memory.json"), JSON.stringify(samples, null, 1));
  }
  const first = samples[Math.floor(samples.length / 4)], last = samples[samples.length - 1];
  const mb = (b) => (b / 2 ** 20).toFixed(1);
  console.log(`operator: ${SOAK_S} s; heap ${mb(first.heap)} → ${mb(last.heap)} MB, app wasm ${mb(first.app)} → ${mb(last.app)} MB, worker wasm ${mb(first.worker)} → ${mb(last.worker)} MB; ${last.log} log entries, ${last.alerts} alerts`);
  // After the first quarter (warm-up), memory must not keep growing. wasm memory never
  // shrinks, so its last value is its peak; the JS heap swings with the collector even right
  // after gc() (the 2-hour run saw single samples of 9–19 MB among 3–7 MB), so its test
  // compares medians: the last quarter's against the second quarter's.
  assert.ok(last.app - first.app <= 2 * 2 ** 20, "app wasm memory is flat");
  assert.ok(last.worker - first.worker <= 4 * 2 ** 20, "worker wasm memory is flat");
  const median = (xs) => [...xs].sort((a, b) => a - b)[Math.floor(xs.length / 2)];
  const n = samples.length;
  const early = median(samples.slice(Math.floor(n / 4), Math.max(Math.floor(n / 2), Math.floor(n / 4) + 1)).map((x) => x.heap));
  const late = median(samples.slice(Math.floor((3 * n) / 4)).map((x) => x.heap));
  if (Number.isFinite(early)) assert.ok(late <= early * 1.5 + 8 * 2 ** 20, `JS heap is flat (median ${mb(early)} → ${mb(late)} MB)`);
  assert.ok(last.log <= 200, "the log is bounded");
  if (last.log > 0) {
    // The banner restarts its flash for every new alert while the page is busy with the live
    // input: read it in one evaluation, polled on a timer. (Playwright's waitForSelector polls
    // on animation frames and timed out here after the soak at fda81de, with the banner on
    // screen; the next frame came 220–280 ms after the request then. Why the frames are that
    // slow on the 2-core VM is not known yet: docs/RELIABILITY.md.)
    const t0 = Date.now();
    const frame = await Promise.race([
      page.evaluate(() => new Promise((r) => { const t = performance.now(); requestAnimationFrame(() => r(performance.now() - t)); })),
      new Promise((r) => setTimeout(() => r(NaN), 5000)),
    ]);
    console.log(`operator: after the soak, next animation frame in ${Number(frame).toFixed(0)} ms, evaluate round trip ${Date.now() - t0} ms`);
    const cls = await page.waitForFunction(() => document.querySelector('[data-testid="alert"]')?.dataset.class ?? null, null, { polling: 100, timeout: 10000 });
    assert.ok(last.alerts > 0);
    assert.match(await cls.jsonValue(), /^\d+$/);
  }
  await page.screenshot({ path: join(ARTIFACTS, "app_operator.png") });
  await page.click('[data-testid="operator-mic"]');
  await page.waitForSelector('[data-testid="operator-mic"][data-state="off"]', { timeout: 10000 });
  await page.click('[data-testid="operator-close"]');
  await page.waitForSelector('[data-testid="upload"]');
});
