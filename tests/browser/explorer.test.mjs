// The HRTF cue explorer in real Chromium: a direction picked with the sliders is rendered
// through the bundled KEMAR set, its ITD readout has the sign of the side, the cue plots
// and the rendered sound's BTFF are drawn, and a bad HRTF file is a clear error that keeps
// the loaded set.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { join } from "node:path";
import { serve, launch, openApp, ARTIFACTS } from "./harness.mjs";

let server, context, page;

before(async () => {
  server = await serve();
  context = await launch();
  page = await openApp(context, server.url);
  await page.click('[data-testid="explorer-open"]');
  await page.waitForSelector('[data-testid="explorer-itd"]', { timeout: 60000 });
});

after(async () => {
  await context?.close();
  await server?.close();
});

/** Moves a range input as a user would (input events). */
async function slide(id, value) {
  await page.locator(`input[data-testid="${id}"]`).evaluate((el, v) => {
    el.value = String(v);
    el.dispatchEvent(new Event("input", { bubbles: true }));
  }, value);
}

const itd = async () => Number(await page.getAttribute('[data-testid="explorer-itd"]', "data-ms"));

async function waitItd(pred, what) {
  await page.waitForFunction(
    (src) => {
      const v = Number(document.querySelector('[data-testid="explorer-itd"]')?.dataset.ms);
      return Number.isFinite(v) && new Function("v", `return ${src}`)(v);
    },
    pred,
    { timeout: 20000 },
  ).catch(() => {});
  const v = await itd();
  assert.ok(new Function("v", `return ${pred}`)(v), `${what}: ITD ${v} ms`);
  return v;
}

test("the ITD readout follows the side of the source", async () => {
  await slide("explorer-elevation", 0);
  await slide("explorer-azimuth", 90);
  const right = await waitItd("v > 0.3", "azimuth +90° (right)");
  await slide("explorer-azimuth", -90);
  const left = await waitItd("v < -0.3", "azimuth −90° (left)");
  await slide("explorer-azimuth", 0);
  const front = await waitItd("Math.abs(v) < 0.1", "azimuth 0° (front)");
  console.log(`explorer ITD: right ${right} ms, left ${left} ms, front ${front} ms`);
  assert.ok(Math.abs(right + left) < 0.1, "left and right mirror each other");
});

test("the front/back twin: same cone, nearly the same ITD, different ear spectra; it can be heard", async () => {
  const twin = async (az, el, want) => {
    await slide("explorer-elevation", el);
    await slide("explorer-azimuth", az);
    await page.waitForFunction((w) => document.querySelector('[data-testid="explorer-twin"]')?.dataset.azimuth === String(w), want, { timeout: 20000 });
    const t = await page.$eval('[data-testid="explorer-twin"]', (e) => ({ ...e.dataset, text: e.textContent }));
    assert.ok(Number(t.itdGapMs) < 0.1, `ITD of ${az}° and its twin differ by ${t.itdGapMs} ms`);
    assert.ok(Number(t.spectralDb) > 2, `the ear spectra of ${az}° and its twin differ by only ${t.spectralDb} dB`);
    assert.match(t.text, new RegExp(`azimuth ${want}°, elevation ${el}°`));
    return t;
  };
  const a = await twin(60, 0, 120);
  const b = await twin(-45, 10, -135);
  console.log(`explorer twins: 60° ↔ 120°: ITD gap ${a.itdGapMs} ms, spectra ${a.spectralDb} dB; −45° ↔ −135°: ${b.itdGapMs} ms, ${b.spectralDb} dB`);
  await page.click('[data-testid="explorer-play-twin"]');
  await page.waitForTimeout(500);
  assert.equal(await page.locator('[data-testid="explorer-error"]').count(), 0, "playing the twin gave no error");
  await page.locator('[data-testid="explorer-twin"]').screenshot({ path: join(ARTIFACTS, "app_explorer_twin.png") });
});

test("the cue plots and the BTFF of the rendered sound are drawn", async () => {
  await slide("explorer-azimuth", 30);
  await slide("explorer-elevation", 30);
  await page.waitForTimeout(500);
  const inked = (id) => page.$eval(`[data-testid="explorer"] canvas[data-testid="${id}"]`, (c) => {
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) if (d[i] < 200 || d[i + 1] < 200 || d[i + 2] < 200) n++;
    return n;
  });
  for (const id of ["explorer-itd-plot", "explorer-ild-plot", "explorer-notch-plot", "btff-ITD", "btff-SC_L"]) {
    assert.ok((await inked(id)) > 100, `${id} is drawn`);
  }
  const used = await page.textContent('[data-testid="explorer"] .readout');
  assert.match(used, /elevation 30°/);
  await page.locator('[data-testid="explorer"]').screenshot({ path: join(ARTIFACTS, "app_explorer.png") });
});

test("a file that is not an HRTF set is a clear error and the loaded set stays", async () => {
  await page.setInputFiles('[data-testid="explorer-sofa"]', { name: "notes.sofa", mimeType: "application/octet-stream", buffer: Buffer.from("hello, not HDF5") });
  await page.waitForSelector('[data-testid="explorer-error"]', { timeout: 10000 });
  assert.match(await page.textContent('[data-testid="explorer-error"]'), /notes\.sofa.*SOFA/);
  await slide("explorer-azimuth", 90);
  await waitItd("v > 0.3", "still rendering with the bundled set");
});

test("let the model localize it: a class sound rendered here is analysed, its direction drawn as the reference", async () => {
  await slide("explorer-elevation", 0);
  await slide("explorer-azimuth", 90);
  await waitItd("v > 0.3", "azimuth +90° before localizing");
  await page.selectOption('[data-testid="explorer-class"]', "alarm");
  await page.click('[data-testid="explorer-localize"]');
  await page.waitForSelector('[data-testid="analysis-status"][data-state="done"]', { timeout: 120000 });
  const status = await page.textContent('[data-testid="analysis-status"]');
  assert.match(status, /explorer: alarm at azimuth 90°, elevation 0°/);
  assert.match(await page.textContent("body"), /Reference labels \(of the demo clip, or the explorer's rendered direction\)/);
  const events = await page.$$eval('[data-testid="event"]', (es) => es.map((e) => ({ ...e.dataset })));
  // What the shipped model makes of it is a measurement, not an expectation (docs/MODEL.md):
  // printed, with its angle to the truth.
  const angle = (a1, e1, a2, e2) => {
    const r = Math.PI / 180, v = (a, e) => [Math.cos(e * r) * Math.cos(a * r), Math.cos(e * r) * Math.sin(a * r), Math.sin(e * r)];
    const [x, y] = [v(a1, e1), v(a2, e2)];
    return Math.acos(Math.max(-1, Math.min(1, x[0] * y[0] + x[1] * y[1] + x[2] * y[2]))) / r;
  };
  for (const e of events) {
    for (const k of ["azimuth", "elevation", "start", "end"]) assert.ok(Number.isFinite(Number(e[k])), `${k}=${e[k]}`);
    console.log(`explorer localize: ${e.label} ${e.start}–${e.end} s at ${e.azimuth}°/${e.elevation}° (${angle(90, 0, Number(e.azimuth), Number(e.elevation)).toFixed(0)}° from the truth)`);
  }
  await page.screenshot({ path: join(ARTIFACTS, "app_explorer_localize.png"), fullPage: true });
});
