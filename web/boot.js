// Starts the app (trunk's inline loader is switched off so the page's CSP can forbid
// inline scripts) and registers the service worker that keeps it working offline.
import init from './app.js';

function fail(message) {
  const p = document.createElement('p');
  p.setAttribute('role', 'alert');
  p.setAttribute('data-testid', 'error');
  p.className = 'error';
  p.textContent = message;
  document.body.prepend(p);
}

if (typeof WebAssembly !== 'object') {
  fail('This browser has no WebAssembly: BiSELD web cannot run here.');
} else {
  init('./app_bg.wasm').catch((e) => fail(`The app could not start: ${e}`));
}

if ('serviceWorker' in navigator && (location.protocol === 'https:' || location.hostname === 'localhost' || location.hostname === '127.0.0.1')) {
  navigator.serviceWorker.register('./sw.js').catch(() => { /* offline use is a bonus, never a blocker */ });
}
