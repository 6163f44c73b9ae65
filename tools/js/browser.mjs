// Headless Chromium for the tools here (viewer.mjs, page.mjs, avatar_probe.mjs): one launch,
// one local file server, one clean-up, so every page runs under the same flags.
import fs from 'node:fs';
import http from 'node:http';
import os from 'node:os';
import path from 'node:path';
import { chromium } from 'playwright-core';

export const CHROMIUM = process.env.AZEEC_CHROMIUM || '/usr/bin/chromium';
// The flags of shared/research/ecosystem.md §4: SwiftShader WebGL2, nothing phones home.
// Playwright adds --headless and --no-sandbox itself.
const ARGS = [
  '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
  '--disable-background-networking', '--disable-component-update', '--disable-sync',
  '--no-first-run', '--disable-quic', '--no-default-browser-check',
];
const MIME = {
  '.html': 'text/html', '.js': 'text/javascript', '.mjs': 'text/javascript', '.glb': 'model/gltf-binary',
  '.json': 'application/json', '.wasm': 'application/wasm',
};

// A browser with a fresh profile folder (under `prefix`) and its first page, in `state`
// ({context, profile}) so that close(state) can end it however the run ends.
export async function launch(state, prefix, { width, height, windowSize = false }) {
  state.profile = fs.mkdtempSync(path.join(os.tmpdir(), prefix));
  state.context = await chromium.launchPersistentContext(state.profile, {
    executablePath: CHROMIUM, headless: true, viewport: { width, height },
    args: windowSize ? [...ARGS, `--window-size=${width},${height}`] : ARGS,
  });
  return state.context.pages()[0] ?? await state.context.newPage();
}

// Serves the file route(pathname) names (null: 404), on a free local port.
export function serve(route) {
  const server = http.createServer((req, res) => {
    const file = route(new URL(req.url, 'http://x').pathname);
    fs.readFile(file ?? '', (err, data) => {
      if (err) { res.writeHead(404).end(); return; }
      res.writeHead(200, { 'content-type': MIME[path.extname(file)] ?? 'application/octet-stream' }).end(data);
    });
  });
  return new Promise((resolve, reject) => {
    server.once('error', reject);
    server.listen(0, '127.0.0.1', () => resolve(server));
  });
}

// The file `rest` of a URL names inside dir, or null where it would leave dir.
export function inside(dir, rest) {
  const p = path.resolve(dir, '.' + decodeURIComponent(rest));
  return p.startsWith(dir + path.sep) ? p : null;
}

export async function close(state) {
  // A close that hangs must not keep us alive: the exit handler of playwright kills the browser.
  await Promise.race([state.context?.close().catch(() => {}), new Promise((r) => setTimeout(r, 5000))]);
  state.server?.close();
  if (state.profile) {
    try {
      fs.rmSync(state.profile, { recursive: true, force: true, maxRetries: 10, retryDelay: 100 });
    } catch {
      // Chromium may still be writing its profile as it exits (a loaded machine): a leftover
      // temporary folder is no reason to fail the check.
    }
  }
}
