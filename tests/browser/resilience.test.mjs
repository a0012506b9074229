// The page under faults (issue 8): it works offline after the first load (service worker),
// a denied microphone is a clear message that leaves the page usable, and a hidden
// (backgrounded) tab keeps analysing.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { readFile } from "node:fs/promises";
import { join } from "node:path";
import { serve, launch, openApp, IDLE, ROOT } from "./harness.mjs";

let server;
before(async () => { server = await serve(); });
after(async () => { await server?.close(); });


test("after the first load the app works offline: model, demo clips and analysis from the cache", async () => {
  const context = await launch();
  try {
    const page = await openApp(context, server.url);
    // Wait until the service worker has cached the app and controls the page.
    await page.evaluate(async () => { await navigator.serviceWorker.ready; });
    await page.reload();
    await page.waitForFunction(() => navigator.serviceWorker.controller !== null, null, { timeout: 30000 });
    await page.waitForSelector(IDLE, { timeout: 60000 });
    // The demo clip itself is cached when first fetched; fetch it once online.
    const index = JSON.parse(await readFile(join(ROOT, "public/demo/index.json"), "utf8"));
    await page.evaluate(async (f) => { await fetch(`./demo/${f.file}`); await fetch(`./demo/${f.labels}`); }, index[0]);
    const before = server.requests.length;
    await context.setOffline(true);
    await page.reload();
    await page.waitForSelector(IDLE, { timeout: 60000 });
    await page.selectOption('[data-testid="demo"]', index[0].file);
    await page.waitForSelector('[data-testid="analysis-status"][data-state="done"]', { timeout: 120000 });
    // Except the browser's own update check of the service worker script: Playwright's offline
    // emulation does not cover the service worker's network (microsoft/playwright#2311), so
    // that check can still reach this server, sometimes (seen in 2 of 3 runs, 2026-12-17);
    // really offline it fails harmlessly and the installed worker stays.
    const reached = server.requests.slice(before).filter((u) => u !== "/sw.js");
    assert.deepEqual(reached, [], "nothing of the app reached the server while offline");
  } finally {
    await context.close();
  }
});

test("a denied microphone is a clear message and the page stays usable", async () => {
  const context = await launch(["--deny-permission-prompts", "--use-fake-device-for-media-stream"]);
  try {
    const page = await openApp(context, server.url);
    await page.click('[data-testid="mic"]');
    await page.waitForSelector('[data-testid="mic"][data-state="error"]', { timeout: 20000 });
    assert.match(await page.textContent('[data-testid="error"]'), /[Mm]icrophone.*(denied|permission|not allowed|no microphone)/);
    // Still usable: a file analysis runs.
    await page.setInputFiles('[data-testid="upload"]', join(ROOT, "tests/data/golden.wav"));
    await page.waitForSelector('[data-testid="analysis-status"][data-state="done"]', { timeout: 120000 });
  } finally {
    await context.close();
  }
});

test("a hidden (backgrounded) tab finishes its analysis", async () => {
  const context = await launch();
  try {
    const page = await openApp(context, server.url);
    // Another tab in front: this one is hidden while the worker analyses.
    await page.setInputFiles('[data-testid="upload"]', join(ROOT, "tests/data/golden.wav"));
    const front = await context.newPage();
    await front.goto("about:blank");
    await front.bringToFront();
    await page.waitForSelector('[data-testid="analysis-status"][data-state="done"]', { timeout: 120000 });
    await front.close();
  } finally {
    await context.close();
  }
});
