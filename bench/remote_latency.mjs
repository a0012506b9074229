// The remote head's end-to-end latency on loopback (docs/BENCHMARKS.md "Remote head"): a
// release `biseld send` loops a demo clip at 32 kHz stereo; headless Chromium's operator view
// listens (CPU backend) for BISELD_BENCH_S seconds (default 60). Reports p50/p95 of the page's
// end-to-end latency (the sender's capture of a result's last sample to the result on the
// page), the page's own p50/p95 over its last 200 results, dropped/late frames, and the
// sender's CPU share (utime + stime over wall time, % of one core, from /proc).
//
//   node bench/remote_latency.mjs            # after `trunk build` and `cargo build --release -p biseld`
//   BISELD_BIN=target/debug/biseld BISELD_BENCH_S=30 node bench/remote_latency.mjs
import { readFileSync } from "node:fs";
import { join } from "node:path";
import { serve, launch, openApp, startSender, ROOT } from "../tests/browser/harness.mjs";

const BIN = process.env.BISELD_BIN ?? join(process.env.CARGO_TARGET_DIR ?? join(ROOT, "target"), "release/biseld");
const SECONDS = Number(process.env.BISELD_BENCH_S ?? 60);
const CLIP = join(ROOT, "public/demo/demo_test_00000.wav");
const TOKEN = "bench-token-0123456789";

function cpuTicks(pid) {
  const f = readFileSync(`/proc/${pid}/stat`, "utf8");
  const rest = f.slice(f.lastIndexOf(")") + 2).split(" ");
  return Number(rest[11]) + Number(rest[12]); // utime, stime (fields 14, 15)
}
const TICKS_PER_S = 100; // USER_HZ on Linux

const server = await serve();
const context = await launch([], { webgpu: process.env.BISELD_BENCH_WEBGPU === "1" });
const sender = await startSender(["--file", CLIP, "--listen", "127.0.0.1:0", "--token", TOKEN], BIN);
try {
  const page = await openApp(context, server.url);
  await page.click('[data-testid="operator-open"]');
  await page.check('[data-testid="source-remote"]');
  await page.fill('[data-testid="remote-url"]', sender.url);
  await page.click('[data-testid="operator-mic"]');
  const st = '[data-testid="remote-state"]';
  await page.waitForFunction((s) => Number(document.querySelector(s)?.dataset.latencyN) >= 10, st, { timeout: 60000, polling: 250 });
  const t0 = Date.now(), c0 = cpuTicks(sender.child.pid);
  const samples = [];
  while (Date.now() - t0 < SECONDS * 1000) {
    await new Promise((r) => setTimeout(r, 250));
    samples.push(Number(await page.$eval(st, (el) => el.dataset.latencyLast)));
  }
  const wall = (Date.now() - t0) / 1000, cpu = (cpuTicks(sender.child.pid) - c0) / TICKS_PER_S;
  const d = await page.$eval(st, (el) => ({ ...el.dataset }));
  const s = [...samples].sort((a, b) => a - b), q = (p) => s[Math.min(s.length - 1, Math.ceil(p * s.length) - 1)];
  console.log(JSON.stringify({
    seconds: SECONDS, samples: s.length, p50_ms: q(0.5), p95_ms: q(0.95), max_ms: s[s.length - 1],
    page_p50_ms: Number(d.latencyP50), page_p95_ms: Number(d.latencyP95), frames: Number(d.received),
    dropped: Number(d.dropped), late: Number(d.late), sender_cpu_percent: +(100 * cpu / wall).toFixed(2),
    binary: BIN,
  }));
} finally {
  sender.child.kill("SIGKILL");
  await context.close();
  await server.close();
}
