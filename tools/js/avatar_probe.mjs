#!/usr/bin/env node
// Pose an avatar .glb in three.js (headless Chromium) and read it back: vertex positions after
// morphs and skinning, and screenshots.
//
//   node avatar_probe.mjs JOB.json
//   JOB = {file, size?: [w, h], steps: [{weights?: {target: w}, rotations?: {joint: [x, y, z, w]},
//          positions?: [[primitive, [vertex, ...]], ...], screenshot?: PNG, view?: {target, distance, yaw, pitch}}]}
//
// Prints {renderer, info, steps: [{positions?, screenshot?}]}. Exit codes: 0 ok, 1 a step failed,
// 2 usage, 3 timeout or browser failure.
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { close, inside, launch, serve } from './browser.mjs';

const HERE = path.dirname(fileURLToPath(import.meta.url));
const THREE_DIR = path.join(HERE, 'node_modules', 'three');

async function run(job, state) {
  const file = path.resolve(job.file);
  state.server = await serve((pathname) => {
    if (pathname === '/') return path.join(HERE, 'avatar_probe.html');
    if (pathname === '/avatar.glb') return file;
    return pathname.startsWith('/three/') ? inside(THREE_DIR, pathname.slice('/three'.length)) : null;
  });
  const base = `http://127.0.0.1:${state.server.address().port}`;
  const [width, height] = job.size ?? [512, 512];
  const page = await launch(state, 'azeec-probe-', { width, height });
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  await page.goto(base + '/');
  await page.waitForFunction(() => window.probeReady === true);
  const renderer = await page.evaluate(() => {
    const gl = document.querySelector('canvas').getContext('webgl2');
    const ext = gl.getExtension('WEBGL_debug_renderer_info');
    return gl.getParameter(ext ? ext.UNMASKED_RENDERER_WEBGL : gl.RENDERER);
  });
  const info = await page.evaluate((u) => window.probe.load(u), base + '/avatar.glb');
  const steps = [];
  for (const step of job.steps) {
    const out = {};
    await page.evaluate(([wt, rot]) => window.probe.pose(wt, rot), [step.weights ?? {}, step.rotations ?? {}]);
    if (step.positions) out.positions = await page.evaluate((r) => window.probe.positions(r), step.positions);
    if (step.screenshot) {
      await page.evaluate((v) => window.probe.shot(v), step.view ?? { target: [0, -0.03, 0.02], distance: 0.3 });
      await page.screenshot({ path: step.screenshot });
      out.screenshot = step.screenshot;
    }
    steps.push(out);
  }
  if (errors.length) throw new Error(errors.join('; '));
  return { renderer, info, steps };
}

async function main() {
  if (process.argv.length !== 3) {
    console.error('usage: node avatar_probe.mjs JOB.json');
    return 2;
  }
  const job = JSON.parse(fs.readFileSync(process.argv[2], 'utf8'));
  const state = {};
  let timer;
  const timeout = new Promise((_, reject) => { timer = setTimeout(() => reject(new Error('timed out')), 60000); });
  let out;
  try {
    out = await Promise.race([run(job, state), timeout]);
  } catch (err) {
    console.error(`avatar_probe.mjs: ${String(err.message ?? err).split('\n')[0]}`);
    return 3;
  } finally {
    clearTimeout(timer);
    await close(state);
  }
  await new Promise((resolve) => process.stdout.write(JSON.stringify(out) + '\n', resolve));
  return 0;
}

process.exit(await main());
