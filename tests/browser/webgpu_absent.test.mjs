// A page served before its WebGPU worker was built (scripts/serve.sh serves the CPU page first
// and builds the worker after it): choosing WebGPU must say that the worker is not on the
// server yet and how to get it, stay on the CPU, and analyse files there. The server answers
// 404 for the worker's files, as a dist/ without them does.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { readFile } from "node:fs/promises";
import { join } from "node:path";
import { serve, launch, openApp, chooseBackend, firstSeconds, analysed, ROOT, ARTIFACTS } from "./harness.mjs";

let server, context, page;

before(async () => {
  server = await serve({ missing: ["/gpu_worker_loader.js", "/gpu_worker.js", "/gpu_worker_bg.wasm"] });
  context = await launch();
  page = await openApp(context, server.url);
});

after(async () => {
  await context?.close();
  await server?.close();
});

test("without the WebGPU worker on the server, webgpu says it is not built yet and the CPU analyses", { timeout: 180000 }, async () => {
  const { name, note } = await chooseBackend(page, "webgpu", "could not be used");
  assert.equal(name, "cpu");
  assert.match(note, /WebGPU could not be used \(the WebGPU worker is not on this server yet .*reload the page once it says the worker is ready\)\): analysing on the CPU/i);
  assert.ok(server.heads.includes("/gpu_worker_loader.js"), "the worker's script was looked for (HEAD)");
  assert.deepEqual(server.requests.filter((u) => /gpu_worker/.test(u)), [], "no worker was started from a missing script");

  const clip = firstSeconds(await readFile(join(ROOT, "public/demo/demo_test_h_00000.wav")), 4);
  await page.setInputFiles('[data-testid="upload"]', { name: "early.wav", mimeType: "audio/wav", buffer: clip });
  await analysed(page, "early.wav");
  assert.equal(await page.getAttribute('[data-testid="timing"]', "data-backend"), "cpu");
  await page.screenshot({ path: join(ARTIFACTS, "webgpu_absent.png"), fullPage: true });
});
