// Paired upload timing of two builds of the page (docs/BENCHMARKS.md "Browser"): both pages
// open side by side in one headless Chromium, and the 60-s clip is uploaded to each in turn,
// PAIRS times (A, B, B, A, A, B, …: the order alternates so neither build always goes
// first), each upload on a page idle for 1 s. This VM's speed drifts within minutes, so a
// comparison of rounds minutes apart can mislead; uploads a second apart share the drift.
// Prints each build's median upload → done time and the median of the pairs' B/A ratios.
//   DIST_A=/tmp/dist-before DIST_B=/tmp/dist-after CLIP60=/tmp/browser_bench/clip60.wav node bench/upload_ab.mjs
// Knobs: PAIRS (default 12), QUERY (appended to both pages' address, e.g. "?workers=1").
import { createServer } from "node:http";
import { readFile, stat } from "node:fs/promises";
import { join, normalize, extname } from "node:path";
import { launch, IDLE } from "../tests/browser/harness.mjs";
import { watchDone } from "./upload_watch.mjs";

const CLIP60 = process.env.CLIP60 ?? "/tmp/browser_bench/clip60.wav";
const PAIRS = Number(process.env.PAIRS ?? 12);
const QUERY = process.env.QUERY ?? "";
const TYPES = { ".html": "text/html", ".js": "text/javascript", ".wasm": "application/wasm", ".json": "application/json", ".css": "text/css" };
const median = (a) => { const s = [...a].sort((x, y) => x - y), n = s.length; return n % 2 ? s[(n - 1) / 2] : (s[n / 2 - 1] + s[n / 2]) / 2; };

/** A static server for one build's folder. */
async function serveDir(dir) {
  const server = createServer(async (req, res) => {
    let file = join(dir, normalize(decodeURIComponent(new URL(req.url, "http://x").pathname)));
    try {
      if ((await stat(file)).isDirectory()) file = join(file, "index.html");
      res.writeHead(200, { "content-type": TYPES[extname(file)] ?? "application/octet-stream" });
      res.end(await readFile(file));
    } catch {
      res.writeHead(404).end("not found");
    }
  });
  await new Promise((ok) => server.listen(0, "127.0.0.1", ok));
  return `http://127.0.0.1:${server.address().port}/`;
}

/** A page of the build at `url`, idle, with the done-watcher (bench/upload_watch.mjs). */
async function open(context, url) {
  const page = await context.newPage();
  page.on("pageerror", (e) => console.error("page error:", e.message));
  await page.goto(url + QUERY);
  await page.waitForSelector(IDLE, { timeout: 120000 });
  await watchDone(page);
  return page;
}

/** One upload of the clip: milliseconds from the input's change to status done. */
async function upload(page) {
  await page.waitForTimeout(1000);
  await page.setInputFiles('[data-testid="upload"]', []);
  await page.evaluate(() => { window.__an = {}; document.querySelector('[data-testid="upload"]').addEventListener("change", () => { window.__an = { t0: performance.now() }; }, { once: true, capture: true }); });
  await page.setInputFiles('[data-testid="upload"]', CLIP60);
  await page.waitForFunction(() => window.__an.t1 !== undefined || document.querySelector('[data-testid="error"]'), null, { timeout: 120000 });
  const { t0, t1 } = await page.evaluate(() => window.__an);
  if (t1 === undefined) throw new Error(`analysis failed: ${await page.textContent("body")}`);
  return t1 - t0;
}

const context = await launch();
const pages = { A: await open(context, await serveDir(process.env.DIST_A)), B: await open(context, await serveDir(process.env.DIST_B)) };
const times = { A: [], B: [] }, ratios = [];
for (let i = 0; i < PAIRS; i++) {
  const order = i % 2 ? ["B", "A"] : ["A", "B"];
  const got = {};
  for (const k of order) got[k] = await upload(pages[k]);
  times.A.push(got.A); times.B.push(got.B); ratios.push(got.B / got.A);
  console.error(`pair ${i + 1}: A ${got.A.toFixed(0)} ms, B ${got.B.toFixed(0)} ms`);
}
console.log(`A ${process.env.DIST_A}: median ${median(times.A).toFixed(0)} ms (${times.A.map((x) => x.toFixed(0)).join(", ")})`);
console.log(`B ${process.env.DIST_B}: median ${median(times.B).toFixed(0)} ms (${times.B.map((x) => x.toFixed(0)).join(", ")})`);
console.log(`B/A: median of ${PAIRS} pairs ${median(ratios).toFixed(3)}; B faster in ${ratios.filter((r) => r < 1).length} of ${PAIRS}`);
await context.close();
process.exit(0);
