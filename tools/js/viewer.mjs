#!/usr/bin/env node
// Load glb files in three.js or Babylon.js (headless Chromium) and report morph target
// influences over time.
//
//   node viewer.mjs FILE.glb --times 0,0.5,1.25 [--animation 0] [--screenshot out.png --shot-time 1.0]
//   node viewer.mjs --jobs jobs.json      # [{file, times, animation?, render?, screenshot?, shotTime?}, ...]
//   --engine three (default) | babylon
// render: false reads the weights without drawing each sample (the file is drawn once when loaded).
//
// One file prints {renderer, clips, samples}; --jobs prints {renderer, results: [{file, ...}]}.
// Exit codes: 0 ok, 1 a file failed to load or sample, 2 usage, 3 timeout or browser failure.
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { CHROMIUM, close, inside, launch, serve } from './browser.mjs';

const HERE = path.dirname(fileURLToPath(import.meta.url));
// Each engine: its page, and the package folders the page may load (by URL prefix).
const ENGINES = {
  three: { page: 'viewer.html', serve: { '/three/': path.join(HERE, 'node_modules', 'three') } },
  babylon: {
    page: 'babylon.html',
    serve: {
      '/babylon/core/': path.join(HERE, 'node_modules', '@babylonjs', 'core'),
      '/babylon/loaders/': path.join(HERE, 'node_modules', '@babylonjs', 'loaders'),
    },
  },
};

class UsageError extends Error {}

function parseTimes(s) {
  const times = String(s).split(',').filter((x) => x.trim() !== '').map(Number);
  if (times.length === 0 || times.some((t) => !Number.isFinite(t))) throw new UsageError(`bad --times: ${s}`);
  return times;
}

function parseArgs(argv) {
  const opts = { timeout: 30, engine: 'three' };
  const files = [];
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    const val = () => {
      if (i + 1 >= argv.length) throw new UsageError(`${a} needs a value`);
      return argv[++i];
    };
    if (a === '--times') opts.times = parseTimes(val());
    else if (a === '--animation') opts.animation = Number(val());
    else if (a === '--screenshot') opts.screenshot = val();
    else if (a === '--shot-time') opts.shotTime = Number(val());
    else if (a === '--jobs') opts.jobs = val();
    else if (a === '--timeout') opts.timeout = Number(val());
    else if (a === '--engine') opts.engine = val();
    else if (a.startsWith('-')) throw new UsageError(`unknown option ${a}`);
    else files.push(a);
  }
  let jobs;
  if (opts.jobs) {
    if (files.length) throw new UsageError('give either FILE or --jobs, not both');
    jobs = JSON.parse(fs.readFileSync(opts.jobs, 'utf8'));
    if (!Array.isArray(jobs)) throw new UsageError('--jobs file must hold a JSON list');
    jobs = jobs.map((j) => ({ ...j, times: Array.isArray(j.times) ? j.times : parseTimes(j.times ?? '') }));
  } else {
    if (files.length !== 1 || !opts.times) throw new UsageError('need exactly one FILE and --times');
    jobs = [{ file: files[0], times: opts.times, animation: opts.animation,
      screenshot: opts.screenshot, shotTime: opts.shotTime }];
  }
  for (const j of jobs) {
    if (typeof j.file !== 'string' || !fs.existsSync(j.file)) throw new UsageError(`no such file: ${j.file}`);
    j.animation = j.animation ?? 0;
    if (!Number.isInteger(j.animation) || j.animation < 0) throw new UsageError(`bad animation index: ${j.animation}`);
  }
  if (!(opts.timeout > 0)) throw new UsageError('bad --timeout');
  if (!ENGINES[opts.engine]) throw new UsageError(`unknown --engine ${opts.engine} (three or babylon)`);
  return { jobs, single: !opts.jobs, timeout: opts.timeout, engine: ENGINES[opts.engine] };
}

// Serves only the engine's page, its package files and the job files (by index): nothing else on disk.
function startServer(jobs, engine) {
  return serve((pathname) => {
    const prefix = Object.keys(engine.serve).find((p) => pathname.startsWith(p));
    if (pathname === '/') return path.join(HERE, engine.page);
    if (prefix) return inside(engine.serve[prefix], pathname.slice(prefix.length - 1));
    const m = /^\/files\/(\d+)\.glb$/.exec(pathname);
    return m && jobs[Number(m[1])] ? jobs[Number(m[1])].file : null;
  });
}

async function runJobs(jobs, engine, state) {
  state.server = await startServer(jobs, engine);
  const base = `http://127.0.0.1:${state.server.address().port}`;
  const page = await launch(state, 'azeec-chromium-', { width: 400, height: 300, windowSize: true });
  const pageErrors = [];
  page.on('pageerror', (e) => pageErrors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') pageErrors.push(m.text()); });
  await page.goto(base + '/');
  await page.waitForFunction(() => window.azeecReady === true).catch((e) => {
    throw new Error(`viewer page did not start: ${pageErrors.join('; ') || e.message}`);
  });

  const renderer = await page.evaluate(() => window.azeec.renderer());
  const results = [];
  for (const [i, job] of jobs.entries()) {
    const result = { file: job.file, animation: job.animation };
    try {
      const info = await page.evaluate(([u, a]) => window.azeec.load(u, a), [`${base}/files/${i}.glb`, job.animation]);
      result.clips = info.clips;
      result.samples = await page.evaluate(([t, r]) => window.azeec.sample(t, r), [job.times, job.render ?? true]);
      if (job.screenshot) {
        await page.evaluate((t) => window.azeec.influencesAt(t), job.shotTime ?? job.times[0]);
        await page.screenshot({ path: job.screenshot });
        result.screenshot = job.screenshot;
      }
    } catch (err) {
      result.error = String(err.message ?? err).split('\n')[0];
    }
    results.push(result);
  }
  return { renderer, results };
}

async function main() {
  let args;
  try {
    args = parseArgs(process.argv.slice(2));
  } catch (err) {
    if (!(err instanceof UsageError) && !(err instanceof SyntaxError)) throw err;
    console.error(`viewer.mjs: ${err.message}`);
    console.error('usage: node viewer.mjs FILE.glb --times T,T,... [--animation N] [--screenshot out.png --shot-time T]');
    console.error('       node viewer.mjs --jobs jobs.json   [--timeout SECONDS]');
    console.error('       --engine three (default) | babylon');
    return 2;
  }
  const state = {};
  let timer;
  const timeout = new Promise((_, reject) => {
    timer = setTimeout(() => reject(new Error(`timed out after ${args.timeout} s`)), args.timeout * 1000);
  });
  let out;
  try {
    out = await Promise.race([runJobs(args.jobs, args.engine, state), timeout]);
  } catch (err) {
    console.error(`viewer.mjs: ${String(err.message ?? err).split('\n')[0]} (chromium: ${CHROMIUM})`);
    return 3;
  } finally {
    clearTimeout(timer);
    await close(state);
  }
  const failed = out.results.filter((r) => r.error);
  for (const r of failed) console.error(`viewer.mjs: ${r.file}: ${r.error}`);
  const doc = args.single
    ? { renderer: out.renderer, ...out.results[0] }
    : { renderer: out.renderer, results: out.results };
  // Wait for the pipe to take the whole document before exiting: exit() drops unflushed output.
  await new Promise((resolve) => process.stdout.write(JSON.stringify(doc) + '\n', resolve));
  return failed.length ? 1 : 0;
}

// exit() rather than exitCode: after a timeout a half-launched browser must not keep node alive.
process.exit(await main());
