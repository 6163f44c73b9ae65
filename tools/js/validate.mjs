#!/usr/bin/env node
// Validate glTF/GLB files with the Khronos glTF-Validator.
// Usage: node validate.mjs FILE...
// Prints a JSON list of {file, numErrors, numWarnings, numInfos, numHints, messages}.
// Exit 0 if no file has errors, 1 if some file has, 2 on usage error.
import fs from 'node:fs/promises';
import path from 'node:path';
import validator from 'gltf-validator';

const SEVERITY = ['error', 'warning', 'info', 'hint'];

// External resources (.gltf with uris) may only come from the file's own folder tree:
// a test asset must never make us read arbitrary files.
function resourceLoader(file) {
  const base = path.dirname(path.resolve(file));
  return async (uri) => {
    const rel = decodeURIComponent(uri);
    if (/^[a-z][a-z0-9+.-]*:/i.test(rel) || path.isAbsolute(rel)) {
      throw new Error(`refusing absolute resource uri: ${uri}`);
    }
    const full = path.resolve(base, rel);
    const up = path.relative(base, full);
    if (up === '..' || up.startsWith('..' + path.sep)) {
      throw new Error(`refusing resource outside ${base}: ${uri}`);
    }
    return new Uint8Array(await fs.readFile(full));
  };
}

async function validateFile(file) {
  const data = new Uint8Array(await fs.readFile(file));
  const report = await validator.validateBytes(data, {
    uri: path.basename(file),
    maxIssues: 0,
    writeTimestamp: false,
    externalResourceFunction: resourceLoader(file),
  });
  const { numErrors, numWarnings, numInfos, numHints, messages } = report.issues;
  return {
    file,
    numErrors, numWarnings, numInfos, numHints,
    messages: messages.map(({ code, severity, pointer, message }) => ({
      code, severity: SEVERITY[severity] ?? String(severity), pointer: pointer ?? null, message,
    })),
  };
}

async function main(files) {
  if (files.length === 0 || files.some((f) => f.startsWith('-'))) {
    console.error('usage: node validate.mjs FILE...');
    return 2;
  }
  const results = [];
  for (const file of files) {
    try {
      results.push(await validateFile(file));
    } catch (err) {
      // Unreadable file or undetectable format: report it as an error, not a crash.
      results.push({
        file, numErrors: 1, numWarnings: 0, numInfos: 0, numHints: 0,
        messages: [{ code: 'VALIDATOR_FAILED', severity: 'error', pointer: null, message: String(err?.message ?? err) }],
      });
    }
  }
  process.stdout.write(JSON.stringify(results, null, 2) + '\n');
  return results.some((r) => r.numErrors > 0) ? 1 : 0;
}

process.exitCode = await main(process.argv.slice(2));
