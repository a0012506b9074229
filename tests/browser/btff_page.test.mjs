// The foundation page in real Chromium: upload → BTFF computed in wasm → eight sub-maps;
// bad files → a clear message in [data-testid="error"], never a blank page.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { writeFile } from "node:fs/promises";
import { join } from "node:path";
import { tmpdir } from "node:os";
import { serve, launch, openApp, ROOT, ARTIFACTS } from "./harness.mjs";

const CHANNELS = ["MS_L", "MS_R", "V_L", "V_R", "ITD", "ILD", "SC_L", "SC_R"];
let server, context, page;

before(async () => {
  server = await serve();
  context = await launch();
  page = await openApp(context, server.url, { timeout: 30000 });
});

after(async () => {
  await context?.close();
  await server?.close();
});

function monoWav() {
  const n = 3200, b = Buffer.alloc(44 + n * 2);
  b.write("RIFF", 0); b.writeUInt32LE(36 + n * 2, 4); b.write("WAVEfmt ", 8); b.writeUInt32LE(16, 16);
  b.writeUInt16LE(1, 20); b.writeUInt16LE(1, 22); b.writeUInt32LE(32000, 24); b.writeUInt32LE(64000, 28);
  b.writeUInt16LE(2, 32); b.writeUInt16LE(16, 34); b.write("data", 36); b.writeUInt32LE(n * 2, 40);
  for (let i = 0; i < n; i++) b.writeInt16LE(Math.round(8000 * Math.sin(i / 5)), 44 + 2 * i);
  return b;
}

test("uploading the golden clip draws all eight BTFF sub-maps", async () => {
  await page.setInputFiles('[data-testid="upload"]', join(ROOT, "tests/data/golden.wav"));
  await page.waitForSelector('[data-testid="analysis-status"][data-state="done"]', { timeout: 60000 });
  for (const name of CHANNELS) {
    // Each canvas holds the map: 50 frames wide, 64 bands high, and not one flat colour.
    const info = await page.$eval(`canvas[data-testid="btff-${name}"]`, (c) => {
      const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
      const colours = new Set();
      for (let i = 0; i < d.length; i += 4) colours.add((d[i] << 16) | (d[i + 1] << 8) | d[i + 2]);
      return { w: c.width, h: c.height, colours: colours.size };
    });
    assert.equal(info.w, 50, `${name} width = frames`);
    assert.equal(info.h, 64, `${name} height = bands`);
    assert.ok(info.colours > 10, `${name} shows a map (${info.colours} colours)`);
  }
  const ms = Number(await page.getAttribute('[data-testid="timing"]', "data-ms-per-second"));
  assert.ok(ms > 0 && Number.isFinite(ms), `timing reported: ${ms} ms per second of audio`);
  assert.equal(await page.locator('[data-testid="error"]').count(), 0);
  await page.screenshot({ path: join(ARTIFACTS, "btff_page.png"), fullPage: true });
});

test("a mono file gets a clear error message", async () => {
  const f = join(tmpdir(), "biseld-mono.wav");
  await writeFile(f, monoWav());
  await page.setInputFiles('[data-testid="upload"]', f);
  await page.waitForSelector('[data-testid="analysis-status"][data-state="error"]', { timeout: 30000 });
  const msg = await page.textContent('[data-testid="error"]');
  assert.match(msg, /mono/);
  assert.match(msg, /stereo/);
  await page.screenshot({ path: join(ARTIFACTS, "btff_page_mono_error.png") });
});

test("a text file under a .wav name gets a clear error message", async () => {
  const f = join(tmpdir(), "biseld-not-audio.wav");
  await writeFile(f, "frame,class,azimuth,elevation\n0,1,30,0\n".repeat(50));
  await page.setInputFiles('[data-testid="upload"]', f);
  await page.waitForSelector('[data-testid="analysis-status"][data-state="error"]', { timeout: 30000 });
  assert.match(await page.textContent('[data-testid="error"]'), /not a readable audio file/);
});
