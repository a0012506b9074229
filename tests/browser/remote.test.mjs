// The operator view listening to a remote head: a real `biseld send` loops a demo clip on
// loopback; the page connects with the URL it printed, lists events with directions, shows
// the end-to-end latency, rides out the sender being killed and restarted (reconnect with
// backoff, a new stream), saves its log as label CSV, and is refused with a wrong token.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { readFile } from "node:fs/promises";
import { join } from "node:path";
import { serve, launch, openApp, startSender, ROOT, ARTIFACTS } from "./harness.mjs";

const CLIP = join(ROOT, "public/demo/demo_test_00000.wav");
const TOKEN = "browser-test-token-4567";
let server, context, page;

before(async () => {
  server = await serve();
  context = await launch(["--autoplay-policy=no-user-gesture-required"]);
  page = await openApp(context, server.url);
});

after(async () => {
  await context?.close();
  await server?.close();
});

const state = '[data-testid="remote-state"]';
const attr = (name) => page.$eval(state, (el, n) => el.dataset[n], name);

test("the operator view listens to a remote head, reconnects after a restart, and saves its log", { timeout: 240000 }, async () => {
  let sender = await startSender(["--file", CLIP, "--listen", "127.0.0.1:0", "--token", TOKEN]);
  try {
    await page.click('[data-testid="operator-open"]');
    await page.check('[data-testid="source-remote"]');
    await page.fill('[data-testid="remote-url"]', sender.url);
    await page.click('[data-testid="operator-mic"]');
    await page.waitForSelector(`${state}[data-state="connected"]`, { timeout: 30000 });
    await page.waitForSelector('[data-testid="operator-mic"][data-state="on"]', { timeout: 30000 });
    // Events with directions, from the remote head's audio.
    await page.waitForFunction(() => document.querySelectorAll('[data-testid="operator-log"] li').length >= 2, null, { timeout: 60000, polling: 500 });
    const first = await page.textContent('[data-testid="operator-log"] li');
    assert.match(first, /az -?\d+°\s+el -?\d+°/);
    await page.waitForFunction((s) => Number(document.querySelector(s)?.dataset.latencyN) >= 20, state, { timeout: 30000, polling: 500 });
    const p50 = Number(await attr("latencyP50")), p95 = Number(await attr("latencyP95"));
    console.log(`remote: end-to-end latency p50 ${p50} ms, p95 ${p95} ms over ${await attr("latencyN")} results; ${await attr("received")} frames, ${await attr("dropped")} dropped, ${await attr("late")} late`);
    assert.ok(p50 > 0 && p95 >= p50 && p95 < 2000, `latency p50 ${p50}, p95 ${p95}`);
    assert.equal(await attr("rate"), "32000");

    // The sender dies without a word; the page says so and tries again with backoff.
    sender.child.kill("SIGKILL");
    await page.waitForSelector(`${state}[data-state="reconnecting"]`, { timeout: 15000 });
    assert.match(await page.textContent(state), /connection lost .*trying again in \d/);
    await new Promise((r) => setTimeout(r, 1500));
    const port = sender.port;
    sender = await startSender(["--file", CLIP, "--listen", `127.0.0.1:${port}`, "--token", TOKEN]);
    await page.waitForFunction((s) => {
      const d = document.querySelector(s)?.dataset;
      return d?.state === "connected" && Number(d.reconnects) >= 1 && Number(d.restarts) >= 1;
    }, state, { timeout: 30000, polling: 250 });
    const before = Number(await attr("received"));
    await page.waitForFunction(([s, n]) => Number(document.querySelector(s)?.dataset.received) > n + 20, [state, before], { timeout: 30000, polling: 250 })
      .catch(async (e) => { throw new Error(`${e.message}: ${before} → ${await page.textContent(state)}`); });
    assert.equal(await page.getAttribute('[data-testid="operator-mic"]', "data-state"), "on", "the live session went on through the restart");
    await page.screenshot({ path: join(ARTIFACTS, "app_operator_remote.png") });

    // The log, saved as label CSV on the wall clock.
    const [download] = await Promise.all([page.waitForEvent("download"), page.click('[data-testid="operator-save"]')]);
    assert.match(download.suggestedFilename(), /^biseld-events-\d{4}-\d\d-\d\dT\d\d-\d\d-\d\d\.\d{3}Z\.csv$/);
    const csv = await readFile(await download.path(), "utf8");
    const rows = csv.trim().split("\n");
    assert.ok(rows.length >= 2, csv);
    for (const r of rows) assert.match(r, /^\d+,(\d|1[01]),-?\d+,-?\d+$/);

    // Stop listening; then a wrong token is refused with the sender's reason, not retried.
    await page.click('[data-testid="operator-mic"]');
    await page.waitForSelector('[data-testid="operator-mic"][data-state="off"]', { timeout: 10000 });
    await page.fill('[data-testid="remote-url"]', sender.url.replace(TOKEN, "not-the-token-not-the-token"));
    await page.click('[data-testid="operator-mic"]');
    await page.waitForSelector(`${state}[data-state="refused"]`, { timeout: 15000 });
    assert.match(await page.textContent(state), /wrong token/);
    assert.equal(await page.getAttribute('[data-testid="operator-mic"]', "data-state"), "error");
  } finally {
    sender.child.kill("SIGKILL");
  }
  await page.click('[data-testid="operator-close"]');
  await page.waitForSelector('[data-testid="upload"]');
});
