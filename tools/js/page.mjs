#!/usr/bin/env node
// Drive one page in headless Chromium, a command per line: tests/jsbridge.py's Page sends
// JSON commands on stdin and reads one JSON answer per command on stdout.
//
//   {"op": "goto", "url": "http://127.0.0.1:8130/"}
//   {"op": "eval", "js": "(arg) => window.azeecView.seek(arg)", "arg": 1.0}
//   {"op": "wait", "js": "() => window.azeecView?.ready()", "timeout": 10}
//   {"op": "click", "selector": ".block[data-ref='block:0']"}
//   {"op": "mouse", "steps": [["move", x, y], ["down"], ["move", x, y], ["up"]]}
//   {"op": "box", "selector": "..."}          -> {x, y, width, height} or null
//   {"op": "screenshot", "path": "out.png"}
//   {"op": "log"}                             -> page errors and URLs requested since the last goto
// Answers: {"ok": true, "value": ...} or {"ok": false, "error": "..."}. EOF on stdin closes it.
import readline from 'node:readline';
import { close, launch } from './browser.mjs';

const width = Number(process.env.AZEEC_PAGE_WIDTH || 1280);
const height = Number(process.env.AZEEC_PAGE_HEIGHT || 800);
const state = {};
const log = { errors: [], requests: [] };

async function open() {
  const page = await launch(state, 'azeec-page-', { width, height, windowSize: true });
  page.on('pageerror', (e) => log.errors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') log.errors.push(m.text()); });
  page.on('request', (r) => log.requests.push(r.url().slice(0, 200)));
  return page;
}

async function run(page, cmd) {
  const timeout = (cmd.timeout ?? 20) * 1000;
  switch (cmd.op) {
    case 'goto':
      // the log is of this page: what an earlier one did (a server it lost) is not its error
      await page.goto('about:blank', { timeout });
      log.errors.length = 0;
      log.requests.length = 0;
      await page.goto(cmd.url, { timeout });
      return null;
    case 'eval':
      return page.evaluate(`(${cmd.js})(${JSON.stringify(cmd.arg ?? null)})`);
    case 'wait': {
      // Polled from here: waitForFunction evaluates a string in the page, which its CSP forbids.
      const expr = `(${cmd.js})(${JSON.stringify(cmd.arg ?? null)})`;
      const deadline = Date.now() + timeout;
      for (;;) {
        const value = await page.evaluate(expr);
        if (value) return value;
        if (Date.now() > deadline) throw new Error(`timed out after ${cmd.timeout ?? 20} s waiting for ${cmd.js}`);
        await new Promise((r) => setTimeout(r, 50));
      }
    }
    case 'click':
      await page.click(cmd.selector, { timeout, position: cmd.position });
      return null;
    case 'press':
      await page.keyboard.press(cmd.key);
      return null;
    case 'select':
      await page.selectOption(cmd.selector, cmd.value, { timeout });
      return null;
    case 'mouse':
      for (const [what, x, y] of cmd.steps) {
        if (what === 'move') await page.mouse.move(x, y);
        else if (what === 'down') await page.mouse.down();
        else if (what === 'up') await page.mouse.up();
        else throw new Error(`unknown mouse step ${what}`);
      }
      return null;
    case 'box': {
      const node = await page.$(cmd.selector);
      return node ? node.boundingBox() : null;
    }
    case 'screenshot':
      await page.screenshot({ path: cmd.path, fullPage: false });
      return cmd.path;
    case 'log':
      return log;
    default:
      throw new Error(`unknown op ${cmd.op}`);
  }
}

async function main() {
  const page = await open();
  const lines = readline.createInterface({ input: process.stdin });
  for await (const line of lines) {
    if (!line.trim()) continue;
    let answer;
    try {
      answer = { ok: true, value: await run(page, JSON.parse(line)) ?? null };
    } catch (err) {
      answer = { ok: false, error: String(err.message ?? err).split('\n')[0] };
    }
    await new Promise((resolve) => process.stdout.write(JSON.stringify(answer) + '\n', resolve));
  }
}

try {
  await main();
} finally {
  await close(state);
}
process.exit(0);
