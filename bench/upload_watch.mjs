// When an upload's analysis is done, as the browser benchmarks time it: the page's status in
// its "done" state after it has left it (the previous analysis's "done" is not this one's).
// `watchDone(page)` installs the watcher; set `window.__an = { t0 }` when the upload starts,
// and `window.__an.t1` is the moment it was done (performance.now()).
export const DONE = '[data-testid="analysis-status"][data-state="done"]';

export async function watchDone(page) {
  await page.evaluate((done) => {
    window.__an = {};
    new MutationObserver(() => {
      const a = window.__an;
      if (a.t0 === undefined || a.t1 !== undefined) return;
      if (!document.querySelector(done)) a.left = true;
      else if (a.left) a.t1 = performance.now();
    }).observe(document, { subtree: true, childList: true, attributes: true, characterData: true });
  }, DONE);
}
