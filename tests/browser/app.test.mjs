// The app in real Chromium with the shipped model: a demo clip → events with the right
// classes at the right directions; the backend switch; nothing requested from another
// origin; the CSP holds; a model that fails to load is reported in the page.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { readFile } from "node:fs/promises";
import { join } from "node:path";
import { serve, launch, openApp, chooseBackend, analysed, ROOT, ARTIFACTS } from "./harness.mjs";

let server, context, page;
const csp = [];
const foreign = [];

before(async () => {
  server = await serve();
  context = await launch();
  context.on("request", (r) => { if (!r.url().startsWith(server.url) && !r.url().startsWith("data:") && !r.url().startsWith("blob:")) foreign.push(r.url()); });
  page = await openApp(context, server.url, {
    setup: (p) => p.on("console", (m) => { if (/Content.Security.Policy|Refused to/i.test(m.text())) csp.push(m.text()); }),
  });
});

after(async () => {
  await context?.close();
  await server?.close();
});

const toVec = (az, el) => {
  const t = (az * Math.PI) / 180, p = (el * Math.PI) / 180;
  return [Math.cos(p) * Math.sin(t), Math.cos(p) * Math.cos(t), Math.sin(p)];
};
const angle = (a, b) => {
  const u = toVec(...a), v = toVec(...b);
  const d = Math.min(1, Math.max(-1, u[0] * v[0] + u[1] * v[1] + u[2] * v[2]));
  return (Math.acos(d) * 180) / Math.PI;
};

/** Reference events of a label CSV: runs of frames of one class at one direction. */
function referenceEvents(csv) {
  const rows = csv.trim().split("\n").map((l) => l.split(",").map(Number));
  rows.sort((a, b) => a[1] - b[1] || a[2] - b[2] || a[3] - b[3] || a[0] - b[0]);
  const out = [];
  for (const [f, c, az, el] of rows) {
    const last = out[out.length - 1];
    if (last && last.cls === c && last.az === az && last.el === el && last.end === f) last.end = f + 1;
    else out.push({ cls: c, az, el, start: f, end: f + 1 });
  }
  return out;
}

async function detectedEvents() {
  return page.$$eval('[data-testid="event"]', (rows) => rows.map((r) => ({
    cls: Number(r.dataset.class), label: r.dataset.label, start: Number(r.dataset.start),
    end: Number(r.dataset.end), az: Number(r.dataset.azimuth), el: Number(r.dataset.elevation),
  })));
}

/** For each reference event: the smallest angle to an overlapping detection of its class. */
function matchAll(refs, dets) {
  return refs.map((r) => {
    const cands = dets.filter((d) => d.cls === r.cls && d.start < r.end / 10 && r.start / 10 < d.end);
    return cands.length ? Math.min(...cands.map((d) => angle([d.az, d.el], [r.az, r.el]))) : null;
  });
}

// It runs (it was skipped while the shipped model did not reach the bar); it logs
// every reference event's match. The page finds what the native test finds (18 of 24).
test("each demo clip: its events appear with the right classes, within 20° of the reference", async () => {
  const index = JSON.parse(await readFile(join(ROOT, "public/demo/index.json"), "utf8"));
  let total = 0, found = 0;
  for (const demo of index) {
    await page.selectOption('[data-testid="demo"]', demo.file);
    await analysed(page, demo.file);
    const dets = await detectedEvents();
    const refs = referenceEvents(await readFile(join(ROOT, "public/demo", demo.labels), "utf8"));
    const m = matchAll(refs, dets);
    console.log(`${demo.file}: ${dets.length} detected; reference → angle`, refs.map((r, i) => `${r.cls}@${r.az},${r.el}:${m[i] === null ? "missed" : m[i].toFixed(1)}`).join(" "));
    for (const d of dets) {
      assert.ok(d.cls >= 0 && d.cls < 12 && d.label.length > 0 && d.end > d.start, JSON.stringify(d));
      assert.ok(d.az > -180.0001 && d.az <= 180 && d.el >= -90 && d.el <= 90, JSON.stringify(d));
    }
    total += refs.length;
    found += m.filter((a) => a !== null && a <= 20).length;
    await page.screenshot({ path: join(ARTIFACTS, `app_${demo.file.replace(/\.wav$/, "")}.png`), fullPage: true });
  }
  // The same bar as the native test of the shipped model (tests/tests/shipped_model.rs).
  assert.ok(found * 4 >= total * 3, `only ${found} of ${total} demo events found within 20°`);
  const ms = Number(await page.getAttribute('[data-testid="timing"]', "data-ms-per-second"));
  assert.ok(ms > 0 && Number.isFinite(ms), `timing: ${ms}`);
});

test("the sphere and timeline are drawn, and the sphere turns from the keyboard", async () => {
  const pixels = (id) => page.$eval(`canvas[data-testid="${id}"]`, (c) => {
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let h = 0;
    for (let i = 0; i < d.length; i += 97) h = (h * 31 + d[i]) >>> 0;
    return h;
  });
  const before = await pixels("doa-sphere");
  await page.focus('canvas[data-testid="doa-sphere"]');
  await page.keyboard.press("ArrowRight");
  await page.keyboard.press("ArrowDown");
  assert.notEqual(await pixels("doa-sphere"), before, "the view turned");
  for (const id of ["timeline", "azimuth-track", "elevation-track"]) assert.ok(await pixels(id) !== 0, id);
  await page.locator('canvas[data-testid="doa-sphere"]').screenshot({ path: join(ARTIFACTS, "app_sphere.png") });
});

test("explain on a detected event draws its VAM over the SC-map, computed in the worker", async () => {
  const index = JSON.parse(await readFile(join(ROOT, "public/demo/index.json"), "utf8"));
  await page.selectOption('[data-testid="demo"]', index[0].file);
  await analysed(page, index[0].file); // the test before left another clip's events listed
  await page.waitForSelector('[data-testid="explain"]', { timeout: 10000 });
  const row = page.locator('[data-testid="event"]').first();
  const cls = await row.getAttribute("data-class");
  await row.locator('[data-testid="explain"]').click();
  await page.waitForSelector('[data-testid="vam-panel"][data-state="done"]', { timeout: 120000 });
  const canvas = page.locator('canvas[data-testid="vam"]');
  assert.equal(await canvas.getAttribute("data-class"), cls, "the map is of the event's class");
  assert.equal(await canvas.getAttribute("data-pivot"), "8");
  // The overlay colours some pixels (grey where the VAM is 0, viridis where it is hot).
  const coloured = await canvas.evaluate((c) => {
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) if (Math.abs(d[i] - d[i + 1]) > 8 || Math.abs(d[i + 1] - d[i + 2]) > 8) n++;
    return n;
  });
  assert.ok(coloured > 0, "the VAM overlay is visible");
  assert.match(await page.textContent('[data-testid="vam-panel"]'), /pivot: Trinity module 8/);
  await page.selectOption('[data-testid="vam-submap"]', "4"); // over the ITD-map instead
  assert.match(await page.textContent('[data-testid="vam-panel"]'), /ITD axis/);
  await page.locator('[data-testid="vam-panel"]').screenshot({ path: join(ARTIFACTS, "app_vam.png") });
});

test("cones of confusion: the checkbox (from the keyboard) rings each marker, and unticked the sphere is as before", async () => {
  // On the demo clip the explain test analysed (selecting it again would start a second
  // analysis, racing this test's pixel comparisons).
  await page.waitForSelector('[data-testid="analysis-status"][data-state="done"]', { timeout: 120000 });
  assert.ok(await page.locator('[data-testid="event"]').count() > 0, "the demo clip has detections to ring");
  const hash = () => page.$eval('canvas[data-testid="doa-sphere"]', (c) => {
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let h = 0, n = 0;
    for (let i = 0; i < d.length; i += 4) { h = (h * 31 + d[i] + 7 * d[i + 1] + 13 * d[i + 2]) >>> 0; n += d[i] !== 255 || d[i + 1] !== 255 || d[i + 2] !== 255; }
    return { h, n };
  });
  const plain = await hash();
  const box = page.locator('input[data-testid="cones"]');
  assert.equal(await box.isChecked(), false, "off by default");
  await box.focus();
  await page.keyboard.press("Space");
  assert.equal(await box.isChecked(), true);
  await page.waitForFunction((h) => {
    const c = document.querySelector('canvas[data-testid="doa-sphere"]');
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) n += d[i] !== 255 || d[i + 1] !== 255 || d[i + 2] !== 255;
    return n > h;
  }, plain.n, { timeout: 5000 });
  const ringed = await hash();
  assert.ok(ringed.n > plain.n, `the rings add drawn pixels: ${plain.n} → ${ringed.n}`);
  await page.locator("figure.sphere").first().screenshot({ path: join(ARTIFACTS, "app_sphere_cones.png") });
  await page.keyboard.press("Space");
  await page.waitForFunction((h) => {
    const c = document.querySelector('canvas[data-testid="doa-sphere"]');
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) n += d[i] !== 255 || d[i + 1] !== 255 || d[i + 2] !== 255;
    return n === h;
  }, plain.n, { timeout: 5000 });
  assert.deepEqual(await hash(), plain, "unticked, the same picture as before");
});

test("the backend switch: auto stays on the CPU here and says why; cpu is forced and shown", async () => {
  // Headless Chromium here has only SwiftShader, a software adapter, which `auto` leaves to
  // the CPU; the WebGPU worker (burn's wgpu runtime) is then never even fetched. Forcing
  // webgpu: tests/browser/webgpu.test.mjs.
  const note = () => page.textContent('[data-testid="backend-note"]');
  await page.waitForFunction(() => /software/.test(document.querySelector('[data-testid="backend-note"]')?.textContent ?? ""));
  assert.equal((await page.textContent('[data-testid="backend"]')).trim(), "cpu");
  assert.match(await note(), /SwiftShader/i);
  assert.deepEqual(server.requests.filter((u) => /gpu_worker/.test(u)), [], "auto on a software adapter loads no WebGPU code");
  assert.equal((await chooseBackend(page, "cpu", "as chosen")).name, "cpu");
  await chooseBackend(page, "auto", "software");
});

test("the model line above the results says how trained the loaded model is, from its file", async () => {
  const note = await page.textContent('[data-testid="model-quality"]');
  const m = note.match(/(\d+) epochs \(([\d.]+) h\) of training; validation SELD error ([\d.]+)/);
  assert.ok(m, note);
  assert.ok(Number(m[1]) > 0 && Number(m[2]) > 0, note);
  // The caution follows the score (engine::WEAK_SELD_ERROR = 0.2), not a fixed text.
  assert.equal(/undertrained/.test(note), Number(m[3]) > 0.2, note);
  // And it says, in plain words, how the model does in rooms and on other heads (the file's
  // `conditions`, written by `biseld conditions`).
  assert.match(note, /in a reverberant room its SELD error is [\d.]+, on recorded sounds alone [\d.]+, through \d+ other people's and dummy heads [\d.]+–[\d.]+\./, note);
});

test("no request leaves the page's origin and the CSP is not violated", async () => {
  assert.deepEqual(foreign, []);
  assert.deepEqual(csp, []);
  const meta = await page.getAttribute('meta[http-equiv="Content-Security-Policy"]', "content");
  assert.match(meta, /default-src 'self'/);
  assert.match(meta, /'wasm-unsafe-eval'/);
  // Beyond its own origin the page may open WebSockets only (the remote head), no fetch.
  assert.match(meta, /connect-src 'self' ws: wss:;/);
});

test("a missing or broken model is reported in the page, never a blank page", async () => {
  for (const [url, pattern] of [["./models/missing.biseld", /404/], ["./demo/index.json", /model file cannot be used/]]) {
    const p = await context.newPage();
    await p.goto(`${server.url}?model=${encodeURIComponent(url)}`);
    await p.waitForSelector('[data-testid="analysis-status"][data-state="error"]', { timeout: 60000 });
    const msg = await p.textContent('[data-testid="error"]');
    assert.match(msg, /model/);
    assert.match(msg, pattern);
    await p.close();
  }
});
