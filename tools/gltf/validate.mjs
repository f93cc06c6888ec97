#!/usr/bin/env node
// Usage: node tools/gltf/validate.mjs FILE.glb [more.glb...]
// Runs the Khronos glTF validator on each file and prints one JSON line per file:
//   {"file", "numErrors", "numWarnings", "numInfos", "numHints", "messages", ...}
// Exit: 0 all clean, 1 any file has errors or warnings, 2 usage error / unreadable file.
import { readFile } from 'node:fs/promises';

let validator;
try {
  validator = await import('gltf-validator');
} catch {
  console.error('validate.mjs: gltf-validator is not installed; run: npm ci --prefix tools/gltf');
  process.exit(2);
}

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error('usage: node tools/gltf/validate.mjs FILE.glb [more.glb...]');
  process.exit(2);
}

let status = 0;
for (const file of files) {
  let bytes;
  try {
    bytes = new Uint8Array(await readFile(file));
  } catch (err) {
    console.error(`validate.mjs: cannot read ${file}: ${err.message}`);
    status = 2; // still validate the rest, but unreadable input outranks findings
    continue;
  }
  let report;
  try {
    report = await validator.validateBytes(bytes, {
      uri: file,
      // Force GLB parsing for .glb so garbage gets GLB_INVALID_MAGIC instead of a thrown "could not detect".
      format: file.toLowerCase().endsWith('.glb') ? 'glb' : undefined,
      maxIssues: 0, // unlimited: tests want every message
      writeTimestamp: false, // keep output reproducible
      // Our GLBs must be self-contained: any external URI is a failure, reported by the validator.
      externalResourceFunction: (uri) => Promise.reject(new Error(`external resource not allowed: ${uri}`)),
    });
  } catch (err) {
    // The validator throws on input it cannot classify at all; report it in the same shape.
    const messages = [{ code: 'VALIDATOR_EXCEPTION', message: String(err), severity: 0 }];
    report = { issues: { numErrors: 1, numWarnings: 0, numInfos: 0, numHints: 0, messages, truncated: false } };
  }
  const { numErrors, numWarnings, numInfos, numHints, messages, truncated } = report.issues;
  console.log(JSON.stringify({
    file,
    validatorVersion: report.validatorVersion,
    numErrors, numWarnings, numInfos, numHints, truncated,
    messages,
    info: report.info,
  }));
  if ((numErrors > 0 || numWarnings > 0) && status === 0) status = 1;
}
process.exitCode = status; // not exit(): let stdout drain when piped
