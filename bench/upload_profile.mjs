// What the page's main thread does while a 60-s clip is analysed (docs/BENCHMARKS.md
// "Browser"): RUNS uploads, each with the main thread's task, script, layout and style time
// (Chrome DevTools Protocol `Performance.getMetrics`, before and after), the worker messages
// that arrived by kind, and the long tasks (> 50 ms) with their start after the upload.
// The analysis runs in workers; on a machine with as many cores as it uses, every
// millisecond of the main thread comes out of it.
//   BISELD_DIST=/tmp/biseld-dist-release CLIP60=/tmp/browser_bench/clip60.wav node bench/upload_profile.mjs
// Knobs: RUNS (default 3), QUERY (e.g. "?workers=1").
import { serve, launch, IDLE } from "../tests/browser/harness.mjs";
import { watchDone } from "./upload_watch.mjs";

const CLIP60 = process.env.CLIP60 ?? "/tmp/browser_bench/clip60.wav";
const server = await serve();
const context = await launch();
const page = await context.newPage();
await page.addInitScript(() => {
  window.__msgs = {};
  const W = window.Worker;
  window.Worker = class extends W {
    constructor(...a) { super(...a); this.addEventListener("message", (e) => {
      let k = "?"; try { k = JSON.parse(e.data.msg).kind; } catch {}
      window.__msgs[k] = (window.__msgs[k] ?? 0) + 1; }); }
  };
  window.__long = [];
  new PerformanceObserver((l) => { for (const e of l.getEntries()) window.__long.push([e.startTime, e.duration]); }).observe({ type: "longtask", buffered: true });
});
await page.goto(server.url + (process.env.QUERY ?? ""));
await page.waitForSelector(IDLE, { timeout: 120000 });
await watchDone(page);
const cdp = await context.newCDPSession(page);
await cdp.send("Performance.enable");
const metric = async () => Object.fromEntries((await cdp.send("Performance.getMetrics")).metrics.map((m) => [m.name, m.value]));
for (let i = 0; i < Number(process.env.RUNS ?? 3); i++) {
  await page.setInputFiles('[data-testid="upload"]', []);
  const m0 = await metric();
  await page.evaluate(() => { window.__msgs = {}; window.__long = []; window.__an = { t0: performance.now() }; });
  await page.setInputFiles('[data-testid="upload"]', CLIP60);
  await page.waitForFunction(() => window.__an.t1 !== undefined || document.querySelector('[data-testid="error"]'), null, { timeout: 60000 });
  const m1 = await metric();
  const r = await page.evaluate(() => ({ ms: Math.round(window.__an.t1 - window.__an.t0), msgs: window.__msgs, long: window.__long.map(([s, d]) => [Math.round(s - window.__an.t0), Math.round(d)]) }));
  const text = await page.textContent('[data-testid="analysis-status"]');
  console.log(JSON.stringify({ task_ms: Math.round((m1.TaskDuration - m0.TaskDuration) * 1000), script_ms: Math.round((m1.ScriptDuration - m0.ScriptDuration) * 1000), layout_ms: Math.round((m1.LayoutDuration - m0.LayoutDuration) * 1000), style_ms: Math.round((m1.RecalcStyleDuration - m0.RecalcStyleDuration) * 1000), ...r, text: text.trim().slice(0, 120) }));
  await page.waitForTimeout(500);
}
await context.close();
process.exit(0);
