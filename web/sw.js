// Offline support: the app's files are cached on install; requests are answered from the
// cache first, then from the network (and cached). Same origin only — nothing else is
// ever fetched. Bump VERSION when the file list or the app changes. The WebGPU worker
// (gpu_worker*.js/.wasm, ≈ 5 MB gzipped) is not in the list: it is fetched, and then cached
// by the fetch handler, only when file analysis first runs on WebGPU.
const VERSION = 'biseld-v3';
const FILES = [
  './', './index.html', './boot.js', './style.css', './app.js', './app_bg.wasm', './worker.js',
  './worker_bg.wasm', './worker_loader.js', './models/biseld.f16.biseld', './demo/index.json', './ATTRIBUTION.md',
  './mic-worklet.js', './hrtf/mit_kemar.hrir',
];

self.addEventListener('install', (event) => {
  event.waitUntil(caches.open(VERSION).then((c) => c.addAll(FILES)).then(() => self.skipWaiting()));
});

self.addEventListener('activate', (event) => {
  event.waitUntil(
    caches.keys()
      .then((keys) => Promise.all(keys.filter((k) => k !== VERSION).map((k) => caches.delete(k))))
      .then(() => self.clients.claim()),
  );
});

self.addEventListener('fetch', (event) => {
  const url = new URL(event.request.url);
  if (event.request.method !== 'GET' || url.origin !== self.location.origin) return;
  event.respondWith(
    caches.open(VERSION).then(async (cache) => {
      const hit = await cache.match(event.request, { ignoreSearch: true });
      if (hit) return hit;
      const resp = await fetch(event.request);
      if (resp.ok) cache.put(event.request, resp.clone());
      return resp;
    }),
  );
});
