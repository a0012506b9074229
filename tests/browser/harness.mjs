// Shared harness for the browser tests: a static file server on 127.0.0.1 (loopback only)
// for the trunk build in dist/, and Debian's Chromium with the flags of docs/CONVENTIONS.md §13.
import { createServer } from "node:http";
import { readFile, stat, mkdtemp, mkdir, rm } from "node:fs/promises";
import { extname, join, normalize, resolve } from "node:path";
import { tmpdir } from "node:os";
import { chromium } from "playwright-core";
import { spawn } from "node:child_process";
import { existsSync } from "node:fs";
import { createInterface } from "node:readline";

export const ROOT = resolve(import.meta.dirname, "../..");
export const DIST = process.env.BISELD_DIST ?? join(ROOT, "dist");
export const ARTIFACTS = join(ROOT, "tests/artifacts");

const TYPES = {
  ".html": "text/html; charset=utf-8", ".js": "text/javascript", ".wasm": "application/wasm",
  ".css": "text/css", ".json": "application/json", ".wav": "audio/wav", ".csv": "text/csv",
  ".png": "image/png", ".bin": "application/octet-stream", ".md": "text/markdown",
};

/**
 * Serves DIST on an ephemeral loopback port; resolves to { url, close, requests, heads }.
 * `replace` maps a path (e.g. "/gpu_worker_loader.js") to a body served in its place, with
 * the content type its extension gives: a test's stand-in for one asset.
 * `hold` maps a path to a promise: a request for it is answered (as usual) only once the
 * promise resolves — e.g. a model that is still loading, for as long as a test wants
 * (see `gate`). `missing` lists paths answered 404 as if absent from DIST (a page served before
 * one of its parts was built).
 */
export async function serve({ replace = {}, hold = {}, missing = [] } = {}) {
  // GETs (and the rest) by URL; HEAD requests apart (the analysis worker's check that the
  // WebGPU worker's script exists is no load of it).
  const requests = [], heads = [];
  // `down = true` makes the server drop every connection unanswered, as an unreachable
  // host would (Playwright's offline mode does not reach the service worker's own fetches,
  // microsoft/playwright#2311). `replace` may be changed while serving (a new deploy).
  const state = { down: false };
  const server = createServer(async (req, res) => {
    (req.method === "HEAD" ? heads : requests).push(req.url);
    if (state.down) { req.socket.destroy(); return; }
    const path = normalize(decodeURIComponent(new URL(req.url, "http://x").pathname));
    if (Object.hasOwn(hold, path)) await hold[path];
    if (state.down) { req.socket.destroy(); return; }
    if (missing.includes(path)) { res.writeHead(404).end("not found"); return; }
    if (Object.hasOwn(replace, path)) {
      res.writeHead(200, { "content-type": TYPES[extname(path)] ?? "application/octet-stream" });
      res.end(replace[path]);
      return;
    }
    let file = join(DIST, path);
    if (!file.startsWith(DIST)) { res.writeHead(403).end(); return; }
    try {
      if ((await stat(file)).isDirectory()) file = join(file, "index.html");
      const body = await readFile(file);
      res.writeHead(200, { "content-type": TYPES[extname(file)] ?? "application/octet-stream" });
      res.end(body);
    } catch {
      res.writeHead(404).end("not found");
    }
  });
  await new Promise((ok) => server.listen(0, "127.0.0.1", ok));
  const { port } = server.address();
  return {
    url: `http://127.0.0.1:${port}/`, requests, heads, replace, hold, state,
    close: () => new Promise((ok) => { server.closeAllConnections(); server.close(ok); }),
  };
}

/** A gate for `serve`'s `hold`: `wait` resolves once `open()` is called. */
export function gate() {
  let open;
  const wait = new Promise((ok) => { open = ok; });
  return { wait, open };
}

/**
 * Launches headless Chromium: with software WebGPU via SwiftShader, or, with
 * `{ webgpu: false }`, without the WebGPU flags, where (Debian's Chromium 156, headless)
 * `navigator.gpu` exists but `requestAdapter()` gives no adapter.
 */
export async function launch(extraArgs = [], { webgpu = true } = {}) {
  const userDataDir = await mkdtemp(join(tmpdir(), "biseld-chromium-"));
  const gpuArgs = webgpu
    ? ["--enable-unsafe-webgpu", "--enable-features=Vulkan", "--use-vulkan=swiftshader"]
    : [];
  const args = [
    "--no-sandbox", ...gpuArgs,
    "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic", ...extraArgs,
  ];
  const context = await chromium.launchPersistentContext(userDataDir, {
    executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium", headless: true, args,
    viewport: { width: 1300, height: 1000 },
  });
  // Each profile is ≈ 120 MB; left behind, a few CI runs filled the disk (seen 2026-12-15).
  context.on("close", () => rm(userDataDir, { recursive: true, force: true, maxRetries: 5, retryDelay: 200 }).catch(() => {}));
  await mkdir(ARTIFACTS, { recursive: true });
  return context;
}

/**
 * Chooses `choice` in the page's backend select and waits until the worker has settled
 * (not pending) with a note matching the regex source `noteMatches`; resolves to the backend
 * it runs on and the note.
 */
export async function chooseBackend(page, choice, noteMatches, { timeout = 60000 } = {}) {
  await page.selectOption('[data-testid="backend-select"]', choice);
  await page.waitForFunction((re) => {
    const b = document.querySelector('[data-testid="backend"]');
    const note = document.querySelector('[data-testid="backend-note"]')?.textContent ?? "";
    return b?.dataset.pending === "false" && new RegExp(re).test(note);
  }, noteMatches, { timeout });
  return {
    name: (await page.textContent('[data-testid="backend"]')).trim(),
    note: await page.textContent('[data-testid="backend-note"]'),
  };
}

/** The first `seconds` of a PCM WAV file, as a WAV file (its fmt chunk kept, the data cut). */
export function firstSeconds(wav, seconds) {
  let at = 12, fmt = null;
  while (at + 8 <= wav.length) {
    const id = wav.toString("ascii", at, at + 4), size = wav.readUInt32LE(at + 4);
    if (id === "fmt ") fmt = wav.subarray(at, at + 8 + size);
    if (id === "data") {
      const byteRate = fmt.readUInt32LE(8 + 8), align = fmt.readUInt16LE(8 + 12);
      const n = Math.min(size, Math.floor((seconds * byteRate) / align) * align);
      const head = Buffer.alloc(12);
      head.write("RIFF", 0, "ascii");
      head.writeUInt32LE(4 + fmt.length + 8 + n, 4);
      head.write("WAVE", 8, "ascii");
      const data = Buffer.alloc(8);
      data.write("data", 0, "ascii");
      data.writeUInt32LE(n, 4);
      return Buffer.concat([head, fmt, data, wav.subarray(at + 8, at + 8 + n)]);
    }
    at += 8 + size + (size % 2);
  }
  throw new Error("not a WAV file with fmt and data chunks");
}

/**
 * Waits until the analysis of `name` (a demo clip or an uploaded file) is shown. The status
 * reads "NAME: … events" only then, in the same update as the new event rows; data-state
 * "done" alone may still be the previous input's, and "Analysing NAME: …" names the input
 * while the previous one's events are listed.
 */
export async function analysed(page, name, timeout = 120000) {
  await page.waitForFunction((n) => {
    const s = document.querySelector('[data-testid="analysis-status"]');
    return s?.dataset.state === "done" && s.textContent.startsWith(`${n}:`);
  }, name, { timeout });
}

/** The app's idle status: the model is loaded and the page waits for input. */
export const IDLE = '[data-testid="analysis-status"][data-state="idle"]';

/**
 * Opens the app in a new page of `context`: page errors are logged, `setup(page)` runs
 * before navigation (for listeners that must see the load), and it resolves once the model
 * is loaded (status idle).
 */
export async function openApp(context, url, { setup, timeout = 60000 } = {}) {
  const page = await context.newPage();
  page.on("pageerror", (e) => console.error("page error:", e.message));
  if (setup) setup(page);
  await page.goto(url);
  await page.waitForSelector(IDLE, { timeout });
  return page;
}

// The debug binary the native tests built (scripts/test.sh runs them first), or BISELD_BIN.
export const BISELD_BIN = process.env.BISELD_BIN ?? join(process.env.CARGO_TARGET_DIR ?? join(ROOT, "target"), "debug/biseld");

/** Starts `biseld send`; resolves to { url, port, child } once it printed its URL. */
export function startSender(args, bin = BISELD_BIN) {
  if (!existsSync(bin)) return Promise.reject(new Error(`no biseld binary at ${bin}: build it (cargo build -p biseld) or set BISELD_BIN`));
  const child = spawn(bin, ["send", ...args], { stdio: ["ignore", "pipe", "pipe"] });
  child.stderr.on("data", (d) => process.env.BISELD_SEND_LOG && process.stderr.write(d));
  return new Promise((ok, fail) => {
    const lines = createInterface({ input: child.stdout });
    lines.once("line", (line) => {
      const url = line.replace(/^biseld send: open /, "").trim();
      ok({ url, port: Number(new URL(url.replace(/^ws/, "http")).port), child });
    });
    child.once("exit", (code) => fail(new Error(`biseld send exited (${code}) before printing its URL`)));
  });
}
