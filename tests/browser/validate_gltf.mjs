// Validates glTF/GLB files with the Khronos glTF-Validator (the npm package
// gltf-validator, pinned in package-lock.json) and prints one JSON line per file:
// {"file", "errors", "warnings", "infos", "messages": [first errors]}.
// Exits 1 when any file has an error.
// Usage: node validate_gltf.mjs FILE.glb [FILE.glb ...]
import fs from 'node:fs';
import validator from 'gltf-validator';

let failed = false;
for (const file of process.argv.slice(2)) {
  const data = new Uint8Array(fs.readFileSync(file));
  const report = await validator.validateBytes(data, { maxIssues: 100 });
  const issues = report.issues;
  const errors = issues.messages.filter((m) => m.severity === 0).slice(0, 5).map((m) => `${m.code} ${m.pointer ?? ''}: ${m.message}`);
  console.log(JSON.stringify({ file, errors: issues.numErrors, warnings: issues.numWarnings, infos: issues.numInfos, messages: errors, animations: report.info?.animationCount, morphTargets: report.info?.maxAttributes }));
  if (issues.numErrors > 0) failed = true;
}
process.exit(failed ? 1 : 0);
