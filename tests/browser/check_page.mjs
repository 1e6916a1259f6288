// Opens a wildhand photo page (reconstruct --html, demo) in headless Chromium and checks
// what a person would see:
//   1. no console error, no script error, and nothing fetched over the network;
//   2. the 3D canvas, in a real screenshot, has hand-coloured pixels where the hands are:
//      the area each hand's mesh covers when projected by its camera, computed here from
//      hands.json beside the page (not from the page's own code);
//   3. a drag on a hand changes the canvas.
// Usage: node check_page.mjs PAGE.html [--hands N] [--screenshot OUT.png]
// Prints one JSON line with the measurements; exits 1, naming each failure, if any fails.
import { chromium } from 'playwright-core';
import { readFileSync, existsSync } from 'node:fs';
import { dirname, join, resolve } from 'node:path';
import { pathToFileURL } from 'node:url';

const args = process.argv.slice(2);
const page_path = args.find((a) => !a.startsWith('--') && !/^\d+$/.test(a) && !a.endsWith('.png'));
const opt = (name) => { const i = args.indexOf(name); return i >= 0 ? args[i + 1] : undefined; };
if (!page_path) {
  console.error('usage: node check_page.mjs PAGE.html [--hands N] [--screenshot OUT.png]');
  process.exit(2);
}
const html = readFileSync(page_path, 'utf8');
const kind = (html.match(/<script id="wildhand-data" type="application\/json">\{"kind":"(\w+)"/) || [])[1];
if (!kind) {
  console.error(`${page_path}: not a wildhand page`);
  process.exit(2);
}
const failures = [];
const fail = (m) => failures.push(m);
let scene = { hands: [], width: 1, height: 1 };
if (kind === 'photo') {
  const hands_json = join(dirname(resolve(page_path)), 'hands.json');
  if (!existsSync(hands_json)) {
    console.error(`${hands_json}: missing; the check needs the scene beside the page`);
    process.exit(2);
  }
  scene = JSON.parse(readFileSync(hands_json, 'utf8'));
  if (opt('--hands') !== undefined && scene.hands.length !== Number(opt('--hands'))) fail(`hands.json has ${scene.hands.length} hands, expected ${opt('--hands')}`);
}

// Each hand's projected mesh: its bounding box in the photo's pixels.
function projected_box(h) {
  const c = h.camera, f = c.intrinsics.focal, [cx, cy] = c.intrinsics.principal;
  const box = [Infinity, Infinity, -Infinity, -Infinity];
  for (const [x, y, z] of c.vertices) {
    const u = (f * x) / z + cx, v = (f * y) / z + cy;
    box[0] = Math.min(box[0], u); box[1] = Math.min(box[1], v);
    box[2] = Math.max(box[2], u); box[3] = Math.max(box[3], v);
  }
  return box;
}
const boxes = scene.hands.map(projected_box);

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--disable-background-networking', '--disable-component-update',
    '--disable-sync', '--no-first-run', '--disable-quic', '--disable-features=Translate,MediaRouter'],
});
const t0 = Date.now();
const result = { page: page_path, kind, hands: scene.hands.length };
try {
  const page = await browser.newPage({ viewport: { width: 1280, height: 900 }, deviceScaleFactor: 1 });
  const url = pathToFileURL(resolve(page_path)).href;
  page.on('console', (m) => { if (m.type() === 'error') fail(`console error: ${m.text()}`); });
  page.on('pageerror', (e) => fail(`script error: ${e.message}`));
  await page.route('**/*', (route) => {
    const u = route.request().url();
    if (u === url || u.startsWith('data:') || u.startsWith('blob:')) return route.continue();
    fail(`the page fetched ${u}`);
    return route.abort();
  });
  await page.goto(url);
  await page.waitForSelector('body[data-ready]', { timeout: 60000 });
  const ready = await page.evaluate(() => document.body.dataset.ready);
  if (ready !== '1') fail(`the page did not draw: ${await page.evaluate(() => window.wildhand.errors.join('; '))}`);
  // Screenshots (PNG, base64) are decoded to RGBA pixels in the page: a canvas decodes PNG.
  await page.evaluate(() => {
    window.__decodePng = async (b64) => {
      const img = new Image();
      img.src = `data:image/png;base64,${b64}`;
      await img.decode();
      const c = document.createElement('canvas');
      c.width = img.width; c.height = img.height;
      const g = c.getContext('2d');
      g.drawImage(img, 0, 0);
      return { w: img.width, h: img.height, data: g.getImageData(0, 0, img.width, img.height).data };
    };
  });
  if (kind === 'eval') await evalChecks(page);
  else await photoChecks(page);
  result.console_errors = failures.filter((f) => f.startsWith('console') || f.startsWith('script')).length;
} catch (e) {
  fail(`the check could not run: ${e.message}`);
} finally {
  await browser.close();
}
result.seconds = (Date.now() - t0) / 1000;
result.failures = failures;
console.log(JSON.stringify(result));
process.exit(failures.length ? 1 : 0);

function redraw(page) {
  return page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
}

// Counts, for each pair of PNG screenshots (base64), the pixels whose colour differs by
// more than 48 (sum over channels).
function differing(page, pairs) {
  return page.evaluate(async (pairs) => {
    const out = [];
    for (const [a, b] of pairs) {
      const [A, B] = [(await window.__decodePng(a)).data, (await window.__decodePng(b)).data];
      let n = 0;
      for (let i = 0; i < A.length; i += 4) if (Math.abs(A[i] - B[i]) + Math.abs(A[i + 1] - B[i + 1]) + Math.abs(A[i + 2] - B[i + 2]) > 48) n++;
      out.push(n);
    }
    return out;
  }, pairs);
}

// An evaluation page: the case viewer draws the worst case's keypoints, another case
// replaces them, and a drag turns them.
async function evalChecks(page) {
  const n = await page.$$eval('.case', (c) => c.length);
  result.cases = n;
  if (opt('--cases') !== undefined && n !== Number(opt('--cases'))) fail(`the page shows ${n} cases, expected ${opt('--cases')}`);
  if (!(await page.$('img.pck'))) fail('no PCK plot');
  const canvas = await page.$('#case3d');
  if (!canvas) { fail('no 3D case viewer'); return; }
  const shot = async () => (await canvas.screenshot()).toString('base64');
  await redraw(page);
  const first = await shot();
  const blank = await page.evaluate(() => {
    const c = document.createElement('canvas');
    const v = document.getElementById('case3d');
    c.width = v.clientWidth; c.height = v.clientHeight;
    const g = c.getContext('2d');
    g.fillStyle = getComputedStyle(v).backgroundColor;
    g.fillRect(0, 0, c.width, c.height);
    return c.toDataURL('image/png').split(',')[1];
  });
  if (opt('--screenshot')) await page.screenshot({ path: opt('--screenshot'), fullPage: true });
  let second = first;
  if (n > 1) {
    await page.click('#case-1');
    await redraw(page);
    second = await shot();
  }
  const box = await canvas.boundingBox();
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await page.mouse.down();
  await page.mouse.move(box.x + box.width / 2 + 100, box.y + box.height / 2 + 30, { steps: 8 });
  await page.mouse.up();
  await redraw(page);
  const turned = await shot();
  const [drawn, other, drag] = await differing(page, [[first, blank], [first, second], [second, turned]]);
  Object.assign(result, { drawn_pixels: drawn, other_case_changed: other, drag_changed: drag });
  if (drawn < 200) fail(`the case viewer draws ${drawn} pixels`);
  if (n > 1 && other < 50) fail('clicking another case does not change the 3D view');
  if (drag < 50) fail('a drag does not turn the 3D view');
}

async function photoChecks(page) {
  const stage = await page.$('.stage');
  const rect = await stage.boundingBox();
  // Screenshots of the stage (photo, canvas and all, as composited), decoded in the page.
  const shot = async () => (await stage.screenshot()).toString('base64');
  const shown = await shot();
  if (opt('--screenshot')) await page.screenshot({ path: opt('--screenshot'), fullPage: true });
  await page.click('#show-3d');
  await redraw(page);
  const hidden = await shot();
  await page.click('#show-3d');
  await redraw(page);
  // A drag across hand 1 turns it.
  let dragged = null;
  if (boxes.length) {
    const b = boxes[0];
    const x = rect.x + ((b[0] + b[2]) / 2) * (rect.width / scene.width), y = rect.y + ((b[1] + b[3]) / 2) * (rect.height / scene.height);
    await page.mouse.move(x, y);
    await page.mouse.down();
    await page.mouse.move(x + 120, y + 40, { steps: 8 });
    await page.mouse.up();
    await redraw(page);
    dragged = await shot();
  }
  const colours = await page.evaluate(() => JSON.parse(document.getElementById('wildhand-data').textContent).hands.map((h) => h.colour));
  // The screenshots compared in the page.
  const m = await page.evaluate(async ({ shots, boxes, colours, size }) => {
    const [A, B, C] = await Promise.all(shots.map((b) => (b ? window.__decodePng(b) : null)));
    const kx = A.w / size[0], ky = A.h / size[1]; // screenshot pixels per photo pixel
    const changed = (P, Q, i) => Math.abs(P.data[i] - Q.data[i]) + Math.abs(P.data[i + 1] - Q.data[i + 1]) + Math.abs(P.data[i + 2] - Q.data[i + 2]) > 48;
    const hue = (r, g, b) => {
      const mx = Math.max(r, g, b), mn = Math.min(r, g, b);
      if (mx - mn < 12) return null;
      const h = mx === r ? (g - b) / (mx - mn) : mx === g ? 2 + (b - r) / (mx - mn) : 4 + (r - g) / (mx - mn);
      return ((h * 60) % 360 + 360) % 360;
    };
    const hex = (s) => [1, 3, 5].map((i) => parseInt(s.slice(i, i + 2), 16));
    const want = colours.map((c) => hue(...hex(c)));
    // Each hand's box in screenshot pixels, with a margin of 4% of its side and 3 px.
    const sb = boxes.map((b) => {
      const mx = 0.04 * (b[2] - b[0]) * kx + 3, my = 0.04 * (b[3] - b[1]) * ky + 3;
      return [b[0] * kx - mx, b[1] * ky - my, b[2] * kx + mx, b[3] * ky + my];
    });
    let total = 0, outside = 0, moved = 0;
    const per = boxes.map(() => ({ in: 0, hue_ok: 0, hued: 0 }));
    for (let y = 0; y < A.h; y++) for (let x = 0; x < A.w; x++) {
      const i = 4 * (y * A.w + x);
      if (C && changed(A, C, i)) moved++;
      if (!changed(A, B, i)) continue;
      total++;
      let any = false;
      sb.forEach((b, j) => {
        if (x < b[0] || x > b[2] || y < b[1] || y > b[3]) return;
        any = true;
        per[j].in++;
        const hh = hue(A.data[i], A.data[i + 1], A.data[i + 2]);
        if (hh === null) return;
        per[j].hued++;
        const d = Math.min(Math.abs(hh - want[j]), 360 - Math.abs(hh - want[j]));
        if (d < 35) per[j].hue_ok++;
      });
      if (!any) outside++;
    }
    const area = (b) => Math.max(0, Math.min(b[2], A.w) - Math.max(b[0], 0)) * Math.max(0, Math.min(b[3], A.h) - Math.max(b[1], 0));
    return {
      total, outside, moved, pixels: A.w * A.h,
      coverage: per.map((p, j) => p.in / Math.max(1, area(sb[j]))),
      hue_match: per.map((p) => (p.hued ? p.hue_ok / p.hued : 0)),
    };
  }, { shots: [shown, hidden, dragged], boxes, colours, size: [scene.width, scene.height] });
  const total = m.total;
  result.changed_pixels = total;
  result.outside_share = total ? m.outside / total : null;
  result.coverage = m.coverage;
  result.hue_match = m.hue_match;
  if (!total) fail('the 3D canvas draws nothing over the photo');
  else if (m.outside / total > 0.03) fail(`${(100 * m.outside / total).toFixed(1)}% of the drawn pixels lie outside every hand's projected box`);
  m.coverage.forEach((c, j) => { if (c < 0.25) fail(`hand ${j + 1}: the drawn hand covers ${(100 * c).toFixed(0)}% of its projected box (want 25% or more)`); });
  m.hue_match.forEach((c, j) => { if (c < 0.7) fail(`hand ${j + 1}: ${(100 * c).toFixed(0)}% of its pixels have its colour's hue (want 70% or more)`); });
  if (dragged !== null) {
    result.drag_changed_share = m.moved / m.pixels;
    if (m.moved < 0.2 * total) fail(`a drag changed ${m.moved} pixels of the canvas (the hands cover ${total})`);
  }
}
