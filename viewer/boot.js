// Starts the viewer from what the page carries: every error (thrown, rejected or written with
// console.error) goes into #errors and sets <body data-status="error">, where a reader and
// tests/view_browser.rs both see it; the vendored three.js and the viewer's modules, inlined as
// text, become blob: modules named by an import map, so the page needs no network and no server.
(function () {
  'use strict';
  const errors = [];
  function report(text) {
    errors.push(text);
    const box = document.getElementById('errors');
    box.hidden = false;
    box.textContent = errors.join('\n');
    document.body.dataset.status = 'error';
  }
  window.addEventListener('error', e => report('error: ' + (e.error && e.error.stack ? e.error.stack : e.message)));
  window.addEventListener('unhandledrejection', e => report('error: ' + (e.reason && e.reason.stack ? e.reason.stack : e.reason)));
  const consoleError = console.error.bind(console);
  console.error = function (...args) {
    consoleError(...args);
    report('console.error: ' + args.map(String).join(' '));
  };
  const urls = {};
  for (const s of document.querySelectorAll('script[data-module]')) {
    let text = s.textContent;
    // three.module.min.js imports its core by a relative path, which a blob: URL cannot resolve
    if (s.dataset.module === 'three') text = text.split('"./three.core.min.js"').join('"three/core"');
    urls[s.dataset.module] = URL.createObjectURL(new Blob([text], { type: 'text/javascript' }));
  }
  const map = document.createElement('script');
  map.type = 'importmap';
  map.textContent = JSON.stringify({ imports: urls });
  document.head.appendChild(map);
  import(urls['mvlift/main.js'])
    .then(m => m.start())
    .catch(e => report('error: ' + (e && e.stack ? e.stack : e)));
})();
