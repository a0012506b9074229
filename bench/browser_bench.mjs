// Browser benchmark of BiSELD web (docs/BENCHMARKS.md "Browser"), in headless Chromium via the e2e
// harness (tests/browser/harness.mjs: static server for $BISELD_DIST, Debian's Chromium):
//   1. first-load sizes: every file the page (and its worker) fetches before the app is idle,
//      raw and gzip -9 (node zlib); target < 8 MB gzipped; and, apart, the WebGPU worker's
//      files (gpu_worker*), which the page fetches only once WebGPU is used;
//   2. time to first result: navigation → model loaded, status idle (cold profile each time),
//      with the app wasm's instantiation and the worker's timeline;
//   3. analysis of a 60-s binaural clip (upload → status done) on the CPU (flex-wasm) path;
//      target < 3 s;
//   4. live latency (`[data-testid=live-latency]` data-ms) with Chromium's fake microphone;
//      target < 250 ms.
// Prints a Markdown table and writes JSON to $OUT_DIR/result.json (default /tmp/browser_bench).
// Run it through bench/browser_bench.sh (builds the release app first), or directly:
//   BISELD_DIST=/tmp/biseld-dist-release CLIP60=/tmp/browser_bench/clip60.wav node bench/browser_bench.mjs
// Knobs: RUNS (default 3), LIVE_S (seconds of live samples, default 20), QUERY (appended to
// the page's address for the analysis and live runs, e.g. "?workers=1": the analysis worker
// alone, no CPU helpers).
import { readFile, readdir, writeFile, mkdir } from "node:fs/promises";
import { existsSync } from "node:fs";
import { join } from "node:path";
import { gzipSync } from "node:zlib";
import { cpus, loadavg } from "node:os";
import { execSync } from "node:child_process";
import { serve, launch, chooseBackend, IDLE, DIST } from "../tests/browser/harness.mjs";
import { watchDone } from "./upload_watch.mjs";

const OUT = process.env.OUT_DIR ?? "/tmp/browser_bench";
const CLIP60 = process.env.CLIP60 ?? join(OUT, "clip60.wav");
const RUNS = Number(process.env.RUNS ?? 3);
const LIVE_S = Number(process.env.LIVE_S ?? 20);
const QUERY = process.env.QUERY ?? "";

const median = (a) => { const s = [...a].sort((x, y) => x - y), n = s.length; return n ? (n % 2 ? s[(n - 1) / 2] : (s[n / 2 - 1] + s[n / 2]) / 2) : NaN; };
const pct = (a, p) => { const s = [...a].sort((x, y) => x - y); return s.length ? s[Math.min(s.length - 1, Math.ceil((p / 100) * s.length) - 1)] : NaN; };
const f0 = (x) => (Number.isFinite(x) ? x.toFixed(0) : "–"), f1 = (x) => (Number.isFinite(x) ? x.toFixed(1) : "–");
const mb = (b) => (b / 1e6).toFixed(2);

// In the page, before any script: time the wasm instantiations and the moment the status is idle.
function pageProbe(idleSel) {
  window.__bench = { inst: [], idleAt: null, ready: null };
  // The worker's "ready" message carries its own model fetch + parse time (load_ms).
  const W = window.Worker;
  window.Worker = class extends W {
    constructor(...a) {
      super(...a);
      this.addEventListener("message", (e) => {
        if (e.data?.kind === "ready" && !window.__bench.ready) window.__bench.ready = { at: performance.now(), load_ms: e.data.load_ms };
      });
    }
  };
  for (const k of ["instantiateStreaming", "instantiate"]) {
    const orig = WebAssembly[k];
    WebAssembly[k] = async function (...a) {
      const t = performance.now();
      const r = await orig.apply(this, a);
      window.__bench.inst.push({ fn: k, start: t, ms: performance.now() - t });
      return r;
    };
  }
  new MutationObserver(() => {
    if (window.__bench.idleAt === null && document.querySelector(idleSel)) window.__bench.idleAt = performance.now();
  }).observe(document, { subtree: true, childList: true, attributes: true });
}

/** The target_features custom section of a wasm module ("+simd128", ...). */
function wasmFeatures(buf) {
  let p = 8;
  const leb = () => { let r = 0, s = 0, b; do { b = buf[p++]; r |= (b & 0x7f) << s; s += 7; } while (b & 0x80); return r >>> 0; };
  while (p < buf.length) {
    const id = buf[p++], size = leb(), end = p + size;
    if (id === 0) {
      const nl = leb(), name = buf.subarray(p, p + nl).toString(); p += nl;
      if (name === "target_features") {
        const out = [];
        for (let n = leb(); n > 0; n--) { const pre = String.fromCharCode(buf[p++]), l = leb(); out.push(pre + buf.subarray(p, p + l)); p += l; }
        return out;
      }
    }
    p = end;
  }
  return null;
}

/** One cold load (fresh profile): requests with times, instantiation, idle time, worker timeline. */
async function coldLoad(server) {
  const context = await launch();
  const reqs = [];
  let t0 = 0;
  context.on("request", (r) => reqs.push({ url: r.url(), sw: !!r.serviceWorker(), at: Date.now() - t0, r }));
  context.on("requestfinished", (r) => { const e = reqs.find((x) => x.r === r); if (e) e.doneAt = Date.now() - t0; });
  const page = await context.newPage();
  page.on("pageerror", (e) => console.error("page error:", e.message));
  const workers = [];
  page.on("worker", (w) => workers.push(w));
  await page.addInitScript(pageProbe, IDLE);
  t0 = Date.now();
  await page.goto(server.url);
  await page.waitForSelector(IDLE, { timeout: 120000 });
  const probe = await page.evaluate(() => ({ ...window.__bench, origin: performance.timeOrigin }));
  const nodeIdle = Date.now() - t0;
  // The worker's own resource timings (worker.js, worker_bg.wasm, the model), on the page's clock.
  let worker = [];
  for (const w of workers) {
    try {
      worker = worker.concat(await w.evaluate((origin) => performance.getEntriesByType("resource").map((e) => ({
        name: new URL(e.name).pathname, start: e.startTime + performance.timeOrigin - origin, end: e.responseEnd + performance.timeOrigin - origin,
      })), probe.origin));
    } catch { /* worker gone */ }
  }
  await context.close();
  return { reqs: reqs.map(({ r, ...e }) => e), probe, nodeIdle, worker };
}

/** Raw and gzip -9 bytes of a file of DIST (`path` relative to it). */
async function sizeOf(path) {
  const body = await readFile(join(DIST, path));
  return { raw: body.length, gz: gzipSync(body, { level: 9 }).length };
}

/** `f`'s sizes as a table cell. */
const sizeText = (f) => `${f.raw.toLocaleString("en")} B raw, ${f.gz.toLocaleString("en")} B gzip -9`;

async function sizes(reqs, origin) {
  const files = new Map();
  for (const q of reqs) {
    if (!q.url.startsWith(origin)) continue;
    let path = new URL(q.url).pathname;
    if (path.endsWith("/")) path += "index.html";
    const f = files.get(path) ?? { path, page: false, sw: false };
    if (q.sw) f.sw = true; else f.page = true;
    files.set(path, f);
  }
  for (const f of files.values()) {
    if (!existsSync(join(DIST, f.path))) { f.raw = f.gz = 0; continue; }
    Object.assign(f, await sizeOf(f.path));
  }
  return [...files.values()].sort((a, b) => b.gz - a.gz);
}

/** Uploads the 60-s clip `runs` times; in-page times from the input's change event to status
 * done. `backend`: the backend-select choice (default: the page's own, auto). */
async function analysis60(server, { runs: nRuns = RUNS, backend = null } = {}) {
  const context = await launch();
  const page = await context.newPage();
  page.on("pageerror", (e) => console.error("page error:", e.message));
  await page.goto(server.url + QUERY);
  await page.waitForSelector(IDLE, { timeout: 120000 });
  // The CPU helpers load their model after the page is idle; a person takes longer than
  // this to pick a file.
  await page.waitForTimeout(2000);
  if (backend) {
    const t = Date.now();
    // The switch ends with the backend the page could get (a build without WebGPU, or
    // no adapter, stays on the CPU and says why): wait for the end with any note, not for the name.
    const { name: got, note } = await chooseBackend(page, backend, "", { timeout: 600000 });
    if (got !== backend) {
      console.error(`${backend} asked for, the page stayed on ${got}: ${note}`);
      await context.close();
      return { runs: [], unavailable: note.trim() };
    }
    console.error(`switched to ${backend} in ${Date.now() - t} ms: ${note}`);
  }
  await watchDone(page);
  await page.evaluate(() => {
    document.addEventListener("change", (e) => { if (e.target.dataset?.testid === "upload") window.__an = { t0: performance.now() }; }, true);
  });
  const runs = [];
  for (let i = 0; i < nRuns; i++) {
    await page.waitForSelector('[data-testid="upload"]:not([disabled])');
    // Chromium fires no change event when the same file is set again: clear the input first.
    await page.setInputFiles('[data-testid="upload"]', []);
    await page.evaluate(() => { window.__an = {}; });
    await page.setInputFiles('[data-testid="upload"]', CLIP60);
    await page.waitForFunction(() => window.__an.t1 !== undefined || document.querySelector('[data-testid="error"]'), null, { timeout: 1800000 });
    const { t0, t1 } = await page.evaluate(() => window.__an);
    const text = await page.textContent('[data-testid="analysis-status"]');
    const m = text.match(/([\d.]+) s of audio, (\d+) events; decode (\d+) ms, BTFF (\d+) ms, model (\d+) ms/);
    if (!m) throw new Error(`analysis failed: ${text} ${await page.textContent("body")}`);
    const ranOn = await page.getAttribute('[data-testid="timing"]', "data-backend");
    const workers = Number(await page.getAttribute('[data-testid="timing"]', "data-workers"));
    runs.push({ ms: t1 - t0, audio_s: +m[1], events: +m[2], decode_ms: +m[3], btff_ms: +m[4], model_ms: +m[5], backend: ranOn, workers });
    console.error(`60-s clip run ${i + 1} (${ranOn}, ${workers} workers): ${f0(t1 - t0)} ms (${text.trim()})`);
  }
  await context.close();
  return backend ? { runs } : runs;
}

/** Fake microphone playing the 60-s clip; every new data-ms value for LIVE_S seconds. */
async function live(server) {
  const context = await launch([
    "--use-fake-ui-for-media-stream", "--use-fake-device-for-media-stream", `--use-file-for-fake-audio-capture=${CLIP60}`,
    "--autoplay-policy=no-user-gesture-required",
  ]);
  const page = await context.newPage();
  page.on("pageerror", (e) => console.error("page error:", e.message));
  await page.goto(server.url + QUERY);
  await page.waitForSelector(IDLE, { timeout: 120000 });
  await page.click('[data-testid="mic"]');
  await page.waitForSelector('[data-testid="mic"][data-state="on"]', { timeout: 30000 });
  await page.waitForSelector('[data-testid="live-latency"][data-ms]:not([data-ms=""])', { state: "attached", timeout: 60000 });
  await page.evaluate(() => {
    window.__lat = [];
    window.__long = []; // main-thread long tasks (> 50 ms) while live: rendering competes with the pipeline
    new PerformanceObserver((l) => { for (const e of l.getEntries()) window.__long.push(e.duration); }).observe({ type: "longtask" });
    const el = document.querySelector('[data-testid="live-latency"]');
    new MutationObserver(() => window.__lat.push(Number(el.dataset.ms))).observe(el, { attributes: true, attributeFilter: ["data-ms"] });
  });
  await page.waitForTimeout(LIVE_S * 1000);
  const lat = (await page.evaluate(() => window.__lat)).filter(Number.isFinite);
  const long = await page.evaluate(() => window.__long);
  await page.click('[data-testid="mic"]');
  await context.close();
  return { lat, long };
}

await mkdir(OUT, { recursive: true });
const machine = {
  date: new Date().toISOString(), nproc: cpus().length, cpu: cpus()[0]?.model, load_start: loadavg().map((x) => +x.toFixed(2)),
  chromium: execSync(`${process.env.CHROMIUM ?? "/usr/bin/chromium"} --version 2>/dev/null`).toString().trim(), dist: DIST,
};
const features = {};
for (const w of ["app_bg.wasm", "worker_bg.wasm"]) features[w] = wasmFeatures(await readFile(join(DIST, w)));
console.error("machine:", JSON.stringify(machine), "wasm features:", JSON.stringify(features));

// The WebGPU worker's files: not part of the first load (fetched only once WebGPU is used).
const gpuFiles = [];
for (const name of (await readdir(DIST)).filter((n) => n.startsWith("gpu_worker")).sort()) {
  gpuFiles.push({ path: name, ...(await sizeOf(name)) });
}

const server = await serve();
const loads = [];
for (let i = 0; i < RUNS; i++) {
  loads.push(await coldLoad(server));
  console.error(`cold load ${i + 1}: idle at ${f0(loads[i].probe.idleAt)} ms`);
}
const first = loads[0];
const idleAt = first.probe.idleAt;
const files = await sizes(first.reqs.filter((q) => q.at <= first.nodeIdle), server.url);
const pageFiles = files.filter((f) => f.page);
const swOnly = files.filter((f) => !f.page);
const sum = (fs, k) => fs.reduce((s, f) => s + f[k], 0);
const appInst = (p) => p.inst.find((x) => x.start >= 0)?.ms ?? NaN;
const wk = (w, name) => w.find((e) => e.name.endsWith(name));
const workerTimes = loads.map((l) => {
  const { worker } = l;
  const wasm = wk(worker, "/worker_bg.wasm"), model = wk(worker, "/models/biseld.f16.biseld");
  return { wasm_end: wasm?.end, model_start: model?.start, model_end: model?.end, ready_at: l.probe.ready?.at, worker_load_ms: l.probe.ready?.load_ms };
});
const runs = await analysis60(server);
// WebGPU, forced (headless Chromium here has only SwiftShader, which `auto` leaves to the
// CPU): WEBGPU_RUNS (default 1; 0 skips it).
const gpu = Number(process.env.WEBGPU_RUNS ?? 1) > 0 ? await analysis60(server, { runs: Number(process.env.WEBGPU_RUNS ?? 1), backend: "webgpu" }) : { runs: [] };
const gpuRuns = gpu.runs;
const liveLoad = loadavg()[0];
// A live run that cannot start (e.g. a saturated machine) is reported, not fatal: the other
// figures still print.
const { lat, long } = await live(server).catch((e) => {
  console.error(`live latency not measured: ${e.message.split("\n")[0]}`);
  return { lat: [], long: [] };
});
await server.close();
machine.load_end = loadavg().map((x) => +x.toFixed(2));

const ttfr = loads.map((l) => l.probe.idleAt);
const an = runs.map((r) => r.ms);
const result = {
  machine, wasm_target_features: features,
  first_load: { files: pageFiles, raw_bytes: sum(pageFiles, "raw"), gzip_bytes: sum(pageFiles, "gz"),
    service_worker_extra: swOnly, sw_extra_gzip_bytes: sum(swOnly, "gz") },
  webgpu_worker_files: { files: gpuFiles, raw_bytes: sum(gpuFiles, "raw"), gzip_bytes: sum(gpuFiles, "gz") },
  time_to_idle_ms: { runs: ttfr, median: median(ttfr) },
  app_wasm_instantiate_ms: { runs: loads.map((l) => appInst(l.probe)), median: median(loads.map((l) => appInst(l.probe))) },
  worker_timeline_ms: workerTimes,
  analysis_60s: { runs, median_ms: median(an) },
  analysis_60s_webgpu: { runs: gpuRuns, median_ms: gpuRuns.length ? median(gpuRuns.map((r) => r.ms)) : null, unavailable: gpu.unavailable ?? null },
  live_latency_ms: { samples: lat.length, seconds: LIVE_S, median: median(lat), p95: pct(lat, 95), max: Math.max(...lat), values: lat,
    load_at_start: liveLoad, main_thread_long_tasks: { count: long.length, total_ms: long.reduce((a, b) => a + b, 0), max_ms: Math.max(0, ...long) } },
};
await writeFile(join(OUT, "result.json"), JSON.stringify(result, null, 1));

const med = (k) => median(runs.map((r) => r[k]));
const wt = workerTimes[0];
const rows = [
  ["machine", `${machine.nproc} × ${machine.cpu}; load average ${machine.load_start.join(" / ")} at start, ${machine.load_end.join(" / ")} at end; ${machine.chromium}; ${machine.date}`, ""],
  ["build", `${DIST}; app wasm features: ${(features["app_bg.wasm"] ?? ["?"]).join(" ")}; worker: ${(features["worker_bg.wasm"] ?? ["?"]).join(" ")}`, ""],
  ...pageFiles.map((f) => [`first load: ${f.path.slice(1)}`, sizeText(f), ""]),
  ["**first load total** (" + pageFiles.length + " files)", `${mb(sum(pageFiles, "raw"))} MB raw, **${mb(sum(pageFiles, "gz"))} MB gzip -9**`, "< 8 MB gzipped"],
  ["+ service worker and its precache only", `${swOnly.map((f) => f.path.slice(1)).join(", ") || "none"}: ${mb(sum(swOnly, "raw"))} MB raw, ${mb(sum(swOnly, "gz"))} MB gzip`, ""],
  ["WebGPU worker, fetched only when WebGPU is used", `${gpuFiles.map((f) => `${f.path} ${sizeText(f)}`).join("; ") || "none in this build"}: ${mb(sum(gpuFiles, "raw"))} MB raw, ${mb(sum(gpuFiles, "gz"))} MB gzip -9`, ""],
  ["**time to idle** (navigation → model loaded, cold profile)", `median **${f0(median(ttfr))} ms** (runs ${ttfr.map(f0).join(", ")})`, ""],
  ["app wasm fetch+compile+instantiate (main thread)", `median ${f0(result.app_wasm_instantiate_ms.median)} ms`, ""],
  ["worker timeline (run 1, ms after navigation)", `worker_bg.wasm loaded ${f0(wt.wasm_end)}, model fetch ${f0(wt.model_start)}–${f0(wt.model_end)}, "ready" on the page ${f0(wt.ready_at)} (worker's load_ms ${f0(wt.worker_load_ms)}: fetch + Engine::from_bytes), idle ${f0(idleAt)}`, ""],
  ["**60-s clip analysis** (upload → done, CPU flex-wasm)", `median **${f0(median(an))} ms** (runs ${an.map(f0).join(", ")})`, "< 3 s"],
  ["  of which (worker's own timings, median)", `decode ${f0(med("decode_ms"))} ms, BTFF ${f0(med("btff_ms"))} ms, model ${f0(med("model_ms"))} ms; ${runs[0]?.events} events; CPU workers ${runs.map((r) => r.workers).join(", ")}`, ""],
  ...(gpu.unavailable ? [["60-s clip analysis, WebGPU forced", `not available: ${gpu.unavailable}`, ""]] : []),
  ...gpuRuns.map((r, i) => [`**60-s clip analysis, WebGPU forced** (SwiftShader, run ${i + 1})`, `**${f0(r.ms)} ms** (network ${f0(r.model_ms)} ms; ran on ${r.backend}; ${r.events} events)`, ""]),
  ["**live latency** (fake mic, " + LIVE_S + " s)", `${lat.length} samples: median **${f1(median(lat))} ms**, p95 ${f1(pct(lat, 95))} ms, max ${f1(Math.max(...lat))} ms (${f1(lat.length / LIVE_S)} results/s, 10 expected; load average ${liveLoad.toFixed(2)} at its start)`, "< 250 ms"],
  ["  main thread while live", `${long.length} long tasks (> 50 ms), ${f0(long.reduce((a, b) => a + b, 0))} ms in all (${f0((100 * long.reduce((a, b) => a + b, 0)) / (LIVE_S * 1000))} % of the time), longest ${f0(Math.max(0, ...long))} ms`, ""],
];
console.log("| what | measured | target |\n|---|---|---|\n" + rows.map((r) => `| ${r.join(" | ")} |`).join("\n"));
console.log(`\nJSON: ${join(OUT, "result.json")}`);
