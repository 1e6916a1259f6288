// Loads an animated GLB (wildhand video's hand_K.glb) with three.js's own GLTFLoader (the
// bundle the pages embed) in headless Chromium, as a viewer built on three.js would, and
// prints one JSON line: the morph targets three.js made, the animation clip it read (its
// duration, its track and keyframe times), and where the first `--vertices N` vertices lie
// at every key when that key's weights are applied (base + sum w_k target_k), in the file's
// own frame (before the node's turn).
// Usage: node check_glb.mjs FILE.glb THREE_BUNDLE.js [--vertices N]
import { chromium } from 'playwright-core';
import { readFileSync } from 'node:fs';

const [file, bundle] = process.argv.slice(2);
const i = process.argv.indexOf('--vertices');
const nv = i >= 0 ? Number(process.argv[i + 1]) : 3;
if (!file || !bundle) {
  console.error('usage: node check_glb.mjs FILE.glb THREE_BUNDLE.js [--vertices N]');
  process.exit(2);
}
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  args: ['--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update', '--disable-sync', '--no-first-run'],
});
const errors = [];
try {
  const page = await browser.newPage();
  page.on('pageerror', (e) => errors.push(String(e)));
  await page.setContent('<!doctype html><html><body></body></html>');
  await page.addScriptTag({ content: readFileSync(bundle, 'utf8') });
  const b64 = readFileSync(file).toString('base64');
  const out = await page.evaluate(async ({ b64, nv }) => {
    const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
    const gltf = await new Promise((ok, bad) => new THREE.GLTFLoader().parse(bytes.buffer, '', ok, bad));
    let mesh = null;
    gltf.scene.traverse((o) => { if (o.isMesh && !mesh) mesh = o; });
    const g = mesh.geometry;
    const base = g.attributes.position;
    const targets = g.morphAttributes.position || [];
    const clip = gltf.animations[0];
    const track = clip ? clip.tracks[0] : null;
    const nt = targets.length;
    const keys = track ? track.times.length : 0;
    // At key k the weights are the track's values there; apply them as three.js's shader does.
    const at = [];
    for (let k = 0; k < keys; k++) {
      const w = Array.from(track.values.slice(k * nt, (k + 1) * nt));
      const vs = [];
      for (let v = 0; v < nv; v++) {
        const p = [base.getX(v), base.getY(v), base.getZ(v)];
        for (let t = 0; t < nt; t++) {
          if (w[t] === 0) continue;
          const d = targets[t];
          p[0] += w[t] * d.getX(v); p[1] += w[t] * d.getY(v); p[2] += w[t] * d.getZ(v);
        }
        vs.push(p);
      }
      at.push(vs);
    }
    return {
      targets: nt,
      influences: mesh.morphTargetInfluences ? mesh.morphTargetInfluences.length : 0,
      relative: g.morphTargetsRelative,
      duration: clip ? clip.duration : null,
      track: track ? track.name : null,
      times: track ? Array.from(track.times) : [],
      rotation: mesh.parent ? [mesh.quaternion.x, mesh.quaternion.y, mesh.quaternion.z, mesh.quaternion.w] : null,
      at,
    };
  }, { b64, nv });
  out.errors = errors;
  console.log(JSON.stringify(out));
  process.exitCode = errors.length ? 1 : 0;
} finally {
  await browser.close();
}
