// wildhand's page viewer: reads the page's JSON document and builds the page from it.
// A photo page draws every hand's GLB over the photo by the photo's own pinhole camera;
// an evaluation page shows the metrics, the PCK plot and the worst cases, each in 3D on a
// click. Everything it needs is in the page: three.js (global THREE) and the data.
// window.wildhand reports its state to scripts and tests: ready, errors, hands, view.
(function () {
  'use strict';
  const state = (window.wildhand = { ready: false, errors: [], hands: [], view: null });
  const main = document.getElementById('main');
  const data = JSON.parse(document.getElementById('wildhand-data').textContent);

  function el(tag, attrs, ...children) {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (k === 'class') e.className = v;
      else if (k === 'text') e.textContent = v;
      else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
      else e.setAttribute(k, v);
    }
    for (const c of children) if (c != null) e.append(c);
    return e;
  }
  const SVG = 'http://www.w3.org/2000/svg';
  function svg(tag, attrs) {
    const e = document.createElementNS(SVG, tag);
    for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
    return e;
  }
  function bytes(b64) {
    const s = atob(b64);
    const out = new Uint8Array(s.length);
    for (let i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
    return out;
  }
  function fmt(x, d) {
    if (x === null || x === undefined) return '–';
    if (typeof x === 'number') return Number.isInteger(x) ? String(x) : x.toFixed(d === undefined ? 3 : d);
    if (typeof x === 'boolean') return x ? 'yes' : 'no';
    if (Array.isArray(x)) return x.map((v) => fmt(v, d)).join(', ');
    return String(x);
  }
  function table(rows) {
    const t = el('table');
    for (const [k, v] of rows) t.append(el('tr', {}, el('th', { text: k }), el('td', { text: v })));
    return t;
  }

  // The 2D skeleton of `points` into an SVG group.
  function skeleton(g, points, bones, colour, width) {
    for (const [a, b] of bones) {
      const p = points[a], q = points[b];
      g.append(svg('line', { x1: p[0], y1: p[1], x2: q[0], y2: q[1], stroke: colour, 'stroke-width': width, 'stroke-linecap': 'round' }));
    }
    for (const p of points) g.append(svg('circle', { cx: p[0], cy: p[1], r: width * 1.4, fill: colour }));
  }

  // A WebGL renderer on `canvas`, transparent, redrawn on demand.
  function renderer(canvas) {
    const r = new THREE.WebGLRenderer({ canvas, alpha: true, antialias: true, preserveDrawingBuffer: true });
    r.setClearColor(0x000000, 0);
    r.setPixelRatio(window.devicePixelRatio || 1);
    r.outputColorSpace = THREE.SRGBColorSpace;
    return r;
  }
  // Light from the camera's side (every camera here sits at or near the origin, looking
  // down -z), the same in every view.
  function lights(scene) {
    scene.add(new THREE.HemisphereLight(0xffffff, 0x505060, 1.6));
    const key = new THREE.DirectionalLight(0xffffff, 1.8);
    key.position.set(0.3, 0.5, 1);
    scene.add(key);
  }
  // A camera whose projection is the pinhole (f, cx, cy) of a w x h image, fixed.
  function pinholeCamera(f, cx, cy, w, h) {
    const camera = new THREE.PerspectiveCamera();
    const proj = pinholeProjection(f, cx, cy, w, h, 0.01, 100);
    camera.updateProjectionMatrix = function () {
      this.projectionMatrix.copy(proj);
      this.projectionMatrixInverse.copy(proj).invert();
    };
    camera.updateProjectionMatrix();
    return camera;
  }

  // Drags turn `pick(event)`'s object about its pivot; the wheel calls `zoom`; a double
  // click calls `reset`. Each change calls `draw`.
  function turnable(target, pick, zoom, reset, draw) {
    let drag = null;
    target.addEventListener('pointerdown', (e) => {
      const obj = pick(e);
      if (!obj) return;
      drag = { obj, x: e.clientX, y: e.clientY };
      target.setPointerCapture(e.pointerId);
      e.preventDefault();
    });
    target.addEventListener('pointermove', (e) => {
      if (!drag) return;
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      drag.x = e.clientX;
      drag.y = e.clientY;
      const k = 0.01;
      const q = new THREE.Quaternion()
        .setFromAxisAngle(new THREE.Vector3(0, 1, 0), dx * k)
        .multiply(new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(1, 0, 0), dy * k));
      drag.obj.quaternion.premultiply(q);
      draw();
    });
    const end = () => (drag = null);
    target.addEventListener('pointerup', end);
    target.addEventListener('pointercancel', end);
    target.addEventListener('wheel', (e) => {
      e.preventDefault();
      zoom(e, Math.exp(e.deltaY * 0.001));
      draw();
    }, { passive: false });
    target.addEventListener('dblclick', () => {
      reset();
      draw();
    });
  }

  // The projection of a pinhole camera (focal f, principal point cx, cy, pixel centres at
  // whole numbers) for a w x h image, in three.js's camera frame (y up, looking down -z).
  function pinholeProjection(f, cx, cy, w, h, near, far) {
    const a = (2 * (cx + 0.5)) / w - 1, b = 1 - (2 * (cy + 0.5)) / h;
    return new THREE.Matrix4().set(
      (2 * f) / w, 0, -a, 0,
      0, (2 * f) / h, -b, 0,
      0, 0, -(far + near) / (far - near), (-2 * far * near) / (far - near),
      0, 0, -1, 0);
  }
  // OpenCV's camera frame (x right, y down, z forward) in three.js's: a half turn about x.
  const FROM_OPENCV = new THREE.Matrix4().makeScale(1, -1, -1);

  function photoPage(d) {
    const stage = el('div', { class: 'stage', style: `aspect-ratio: ${d.width} / ${d.height}; width: min(100%, calc(78vh * ${d.width / d.height}))` });
    const img = el('img', { src: d.photo, alt: d.image, class: 'photo', draggable: 'false' });
    const canvas = el('canvas', { class: 'hands3d', id: 'hands3d' });
    const overlay = svg('svg', { class: 'keypoints', viewBox: `-0.5 -0.5 ${d.width} ${d.height}`, preserveAspectRatio: 'none' });
    const lw = Math.max(d.width, d.height) / 400;
    d.hands.forEach((h) => {
      const g = svg('g', {});
      skeleton(g, h.joints2d, d.bones, h.colour, lw);
      overlay.append(g);
    });
    overlay.style.display = 'none';
    stage.append(img, canvas, overlay);

    const show3d = el('input', { type: 'checkbox', id: 'show-3d', checked: '' });
    const showKp = el('input', { type: 'checkbox', id: 'show-keypoints' });
    const photoAlpha = el('input', { type: 'range', id: 'photo-opacity', min: '0', max: '1', step: '0.05', value: '1' });
    const resetBtn = el('button', { id: 'reset', text: 'Back to the photo\u2019s view' });
    const controls = el('div', { class: 'controls' },
      el('label', {}, show3d, ' 3D hands'), el('label', {}, showKp, ' 2D keypoints'),
      el('label', {}, 'photo ', photoAlpha), resetBtn,
      el('span', { class: 'hint', text: 'Drag a hand to turn it, scroll to bring it nearer, double-click to put it back.' }));
    main.append(el('section', { class: 'viewer' }, stage, controls));
    show3d.addEventListener('change', () => (canvas.style.visibility = show3d.checked ? 'visible' : 'hidden'));
    showKp.addEventListener('change', () => (overlay.style.display = showKp.checked ? '' : 'none'));
    photoAlpha.addEventListener('input', () => (img.style.opacity = photoAlpha.value));

    const scene = new THREE.Scene();
    lights(scene);
    const world = new THREE.Group();
    world.matrixAutoUpdate = false;
    world.matrix.copy(FROM_OPENCV);
    scene.add(world);
    // The views: the whole photo, then one close-up per hand; each a renderer on its canvas
    // and the photo's camera, cropped for a close-up.
    const camera = pinholeCamera(d.camera.focal, d.camera.principal[0], d.camera.principal[1], d.width, d.height);
    const views = [{ r: renderer(canvas), canvas, camera, box: stage }];

    let pending = false;
    function draw() {
      if (pending) return;
      pending = true;
      requestAnimationFrame(() => {
        pending = false;
        for (const v of views) {
          const w = Math.max(1, Math.round(v.box.clientWidth)), h = Math.max(1, Math.round(v.box.clientHeight));
          if (v.canvas.width !== Math.round(w * v.r.getPixelRatio()) || v.canvas.height !== Math.round(h * v.r.getPixelRatio())) v.r.setSize(w, h, false);
          v.r.render(scene, v.camera);
        }
        state.view = state.hands.map((h) => ({ quaternion: h.pivot.quaternion.toArray(), position: h.pivot.position.toArray() }));
      });
    }
    window.addEventListener('resize', draw);

    const loader = new THREE.GLTFLoader();
    const parse = (b64, label) => new Promise((resolve, reject) => loader.parse(bytes(b64).buffer, '', resolve, (e) => reject(new Error(`hand ${label}: ${e && e.message ? e.message : e}`))));
    const loads = d.hands.map((h, k) => Promise.all([parse(h.glb, h.label), h.runner_up_glb ? parse(h.runner_up_glb, `${h.label} (runner-up)`) : null]).then(([gltf, alt]) => {
      const material = new THREE.MeshStandardMaterial({ color: new THREE.Color(h.colour), roughness: 0.55, metalness: 0.0, side: THREE.DoubleSide });
      gltf.scene.traverse((o) => { if (o.isMesh) o.material = material; });
      const box = new THREE.Box3().setFromObject(gltf.scene);
      const centre = box.getCenter(new THREE.Vector3());
      const pivot = new THREE.Group();
      pivot.position.copy(centre);
      gltf.scene.position.copy(centre).negate();
      pivot.add(gltf.scene);
      // A close call's runner-up turns with the hand, hidden until its card asks for it.
      if (alt) {
        alt.scene.traverse((o) => { if (o.isMesh) o.material = material; });
        alt.scene.position.copy(centre).negate();
        alt.scene.visible = false;
        pivot.add(alt.scene);
      }
      world.add(pivot);
      state.hands[k] = { label: h.label, pivot, centre, colour: h.colour, main: gltf.scene, alt: alt ? alt.scene : null };
    }));

    // The hand nearest the pointer on `view`, by its centre's place on the screen.
    function nearest(e, view) {
      const rect = view.canvas.getBoundingClientRect();
      let best = null, bestD = Infinity;
      for (const h of state.hands) {
        const p = h.pivot.position.clone().applyMatrix4(FROM_OPENCV).project(view.camera);
        const x = rect.left + ((p.x + 1) / 2) * rect.width, y = rect.top + ((1 - p.y) / 2) * rect.height;
        const dd = (x - e.clientX) ** 2 + (y - e.clientY) ** 2;
        if (dd < bestD) { bestD = dd; best = h; }
      }
      if (best) select(best);
      return best ? best.pivot : null;
    }
    function select(h) {
      document.querySelectorAll('.hand').forEach((c) => c.classList.toggle('selected', c.dataset.label === h.label));
    }
    function reset() {
      for (const h of state.hands) {
        h.pivot.quaternion.identity();
        h.pivot.position.copy(h.centre);
      }
    }
    // The wheel moves the hand under the pointer along its line of sight: its centre stays
    // on the same pixel and it grows as it nears.
    function zoomer(pick) {
      return (e, k) => {
        const p = pick(e);
        if (!p) return;
        const h = state.hands.find((x) => x.pivot === p);
        const now = p.position.length() / h.centre.length();
        p.position.copy(h.centre).multiplyScalar(Math.min(3, Math.max(0.2, now * k)));
      };
    }
    const pickMain = (e) => nearest(e, views[0]);
    turnable(canvas, pickMain, zoomer(pickMain), reset, draw);
    // A hand's close-up: the photo's camera cropped to a square around its keypoints (1.6x
    // their box), over the same crop of the photo; a drag there turns that hand.
    function closeup(h, k) {
      const xs = h.joints2d.map((p) => p[0]), ys = h.joints2d.map((p) => p[1]);
      const side = 1.6 * Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys), 8);
      const x0 = (Math.max(...xs) + Math.min(...xs)) / 2 - side / 2, y0 = (Math.max(...ys) + Math.min(...ys)) / 2 - side / 2;
      const S = 480; // the close-up's own pixel grid (the camera's units for it)
      const box = el('div', { class: 'closeup' });
      const back = el('canvas', { width: S, height: S });
      const c3 = el('canvas', { class: 'hand3d', id: `hand3d-${k + 1}` });
      box.append(back, c3);
      const draw2d = () => back.getContext('2d').drawImage(img, (x0 + 0.5) * img.naturalWidth / d.width, (y0 + 0.5) * img.naturalHeight / d.height,
        side * img.naturalWidth / d.width, side * img.naturalHeight / d.height, 0, 0, S, S);
      if (img.complete) draw2d(); else img.addEventListener('load', draw2d);
      const z = S / side;
      const cam = pinholeCamera(d.camera.focal * z, (d.camera.principal[0] - x0) * z - 0.5, (d.camera.principal[1] - y0) * z - 0.5, S, S);
      const view = { r: renderer(c3), canvas: c3, camera: cam, box };
      views.push(view);
      const pick = () => { select(state.hands[k]); return state.hands[k].pivot; };
      turnable(c3, pick, zoomer(pick), reset, draw);
      return box;
    }
    resetBtn.addEventListener('click', () => { reset(); draw(); });

    // The hands' cards.
    const cards = el('section', { class: 'cards' });
    d.hands.forEach((h, k) => {
      const rec = h.record, cam = rec.camera, pl = rec.plausibility;
      const rows = [
        ['side', rec.is_left ? 'left' : 'right'],
        ['detector confidence', fmt(rec.confidence)],
        ['distance from the camera', cam ? `${fmt(cam.translation[2], 2)} m` : '–'],
        ['place in the camera frame', cam ? `${fmt(cam.translation, 3)} m` : '–'],
        ['reprojection error', cam ? `${fmt(cam.reprojection_rms_px, 1)} px rms, ${fmt(cam.reprojection_max_px, 1)} px max` : '–'],
        ['solved by', rec.fit && rec.fit.start ? `fit from ${rec.fit.start}` : d.solver],
        ['shape (betas)', fmt(rec.betas, 2)],
        ['pose', fmt(rec.pose, 2)],
        ['rotation (axis-angle)', fmt(rec.rot, 3)],
        ['weak-perspective scale, offset', `${fmt(rec.s, 1)} px/m, ${fmt(rec.t, 1)} px`],
      ];
      const sd = rec.side, other = rec.is_left ? 'right' : 'left';
      if (sd) {
        const looks = sd.appearance == null ? 'not read' : `${fmt(1 / (1 + Math.exp(-sd.appearance)), 2)} left`;
        rows.push(['side decided by', `${sd.reading === 'evidence' ? 'the evidence, against the detector' : 'the detector, with the evidence'}: odds ${fmt(Math.exp(sd.log_odds), 1)} to 1`]);
        rows.push(['side evidence', `handedness ${fmt(sd.handedness, 2)} right; the pixels ${looks}; depth agreement ${fmt(sd.agreement, 2)}${sd.other_agreement == null ? '' : ` (the ${other} hand ${fmt(sd.other_agreement, 2)})`}`]);
      }
      if (pl) {
        rows.push(['worst joint', `${pl.worst_joint.joint} ${pl.worst_joint.angle}`]);
        rows.push(['deepest overlap', `${fmt(pl.penetration_mm, 1)} mm${pl.penetration_between ? ` (${pl.penetration_between})` : ''}`]);
      }
      const warnings = [...((pl && pl.warnings) || [])];
      if (h.weak_placement) warnings.push('not placed by the pinhole fit: drawn at the weak-perspective camera\u2019s depth');
      if (h.close_call) {
        warnings.push(`a close call: the ${other} hand, its depth mirrored, is nearly as likely (odds ${fmt(Math.exp(sd.log_odds), 1)} to 1); it is in hands.json as runner_up, in views.png, and below`);
      }
      const n = k + 1;
      const swap = h.runner_up_glb ? el('label', { class: 'runner-up' }, el('input', { type: 'checkbox', id: `runner-up-${n}` }), ` show the runner-up instead (the ${other} hand, its depth mirrored)`) : null;
      if (swap) {
        swap.querySelector('input').addEventListener('change', (e) => {
          const s = state.hands[k];
          if (!s || !s.alt) return;
          s.alt.visible = e.target.checked;
          s.main.visible = !e.target.checked;
          draw();
        });
      }
      const card = el('article', { class: 'hand', 'data-label': h.label },
        el('h2', {}, el('span', { class: 'swatch', style: `background:${h.colour}` }), `Hand ${h.label}`),
        closeup(h, k),
        warnings.length ? el('ul', { class: 'warnings' }, ...warnings.map((w) => el('li', { text: w }))) : el('p', { class: 'ok', text: 'No warning: every joint within its range, no overlap.' }),
        ...(swap ? [swap] : []),
        table(rows),
        el('p', { class: 'downloads' },
          el('a', { href: `data:model/gltf-binary;base64,${h.glb}`, download: `hand_${n}.glb`, text: `hand_${n}.glb` }), ' ',
          el('a', { href: `data:text/plain;base64,${h.obj}`, download: `hand_${n}.obj`, text: `hand_${n}.obj` }),
          el('span', { class: 'hint', text: ' (camera frame, metres: x right, y down, z forward)' })));
      card.addEventListener('click', () => select(state.hands[k]));
      cards.append(card);
    });
    if (!d.hands.length) cards.append(el('p', { text: 'No hand.' }));
    main.append(cards);
    return Promise.all(loads).then(() => {
      draw();
      return new Promise((res) => requestAnimationFrame(() => requestAnimationFrame(res)));
    });
  }

  // A 3D view of one case's keypoints: truth and prediction, turned by dragging.
  function caseViewer(d) {
    const canvas = el('canvas', { class: 'case3d', id: 'case3d' });
    const caption = el('p', { class: 'caption', text: 'Click a case to see its keypoints in 3D.' });
    const box = el('section', { class: 'case-viewer' }, el('h2', { text: 'The case in 3D' }), canvas, caption,
      el('p', { class: 'hint' }, el('span', { class: 'swatch', style: 'background:#22a06b' }), ' truth ',
        el('span', { class: 'swatch', style: 'background:#6f5cf0' }), ' prediction. Drag to turn, scroll to zoom, double-click to reset.'));
    const r = renderer(canvas);
    const scene = new THREE.Scene();
    const camera = new THREE.PerspectiveCamera(35, 1, 0.001, 10);
    camera.position.set(0, 0, 0.45);
    lights(scene);
    const pivot = new THREE.Group();
    const world = new THREE.Group();
    world.matrixAutoUpdate = false;
    world.matrix.copy(FROM_OPENCV);
    world.add(pivot);
    scene.add(world);
    function draw() {
      const w = canvas.clientWidth || 400, h = canvas.clientHeight || 400;
      r.setSize(w, h, false);
      camera.aspect = w / h;
      camera.updateProjectionMatrix();
      r.render(scene, camera);
    }
    function joints(points, colour, centre) {
      const g = new THREE.Group();
      const pos = [];
      for (const [a, b] of d.bones) pos.push(...points[a].map((x, i) => x - centre[i]), ...points[b].map((x, i) => x - centre[i]));
      const geo = new THREE.BufferGeometry();
      geo.setAttribute('position', new THREE.Float32BufferAttribute(pos, 3));
      g.add(new THREE.LineSegments(geo, new THREE.LineBasicMaterial({ color: colour })));
      const ball = new THREE.SphereGeometry(0.004, 12, 8);
      const mat = new THREE.MeshStandardMaterial({ color: colour, roughness: 0.5 });
      for (const p of points) {
        const m = new THREE.Mesh(ball, mat);
        m.position.set(p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]);
        g.add(m);
      }
      return g;
    }
    function show(c) {
      pivot.clear();
      pivot.quaternion.identity();
      camera.position.set(0, 0, 0.45);
      const pts = c.gt3d || c.pred3d;
      if (!pts) {
        caption.textContent = `${c.id}: no 3D keypoints`;
        draw();
        return;
      }
      const centre = [0, 1, 2].map((i) => pts.reduce((s, p) => s + p[i], 0) / pts.length);
      if (c.gt3d) pivot.add(joints(c.gt3d, 0x22a06b, centre));
      if (c.pred3d) pivot.add(joints(c.pred3d, 0x6f5cf0, centre));
      caption.textContent = `${c.id}: ${fmt(c.error, 1)} ${c.unit}`;
      draw();
    }
    turnable(canvas, () => pivot, (e, k) => camera.position.multiplyScalar(k), () => { pivot.quaternion.identity(); camera.position.set(0, 0, 0.45); }, draw);
    return { box, show, draw };
  }

  function evalPage(d) {
    const m = d.metrics || {};
    const rows = [];
    const keys = [['count', 'samples'], ['epe3d_mm', 'mean 3D error (mm)'], ['auc3d', 'AUC'], ['auc3d_range_mm', 'AUC range (mm)'], ['pa_mpjpe_mm', 'PA-MPJPE (mm)'], ['epe2d_px', 'mean 2D error (px)']];
    for (const [k, name] of keys) if (k in m) rows.push([name, fmt(m[k], 3)]);
    if (m.freihand) for (const [k, v] of Object.entries(m.freihand)) rows.push([`FreiHAND ${k}`, fmt(v, 4)]);
    for (const [n, a] of d.reference_auc) rows.push([`${n}: AUC`, fmt(a, 3)]);
    main.append(el('section', { class: 'metrics' }, el('h2', { text: `${m.dataset || ''} ${m.split || ''}`.trim() || 'Metrics' }), table(rows)));
    if (d.plot) main.append(el('section', { class: 'plot' }, el('img', { src: d.plot, alt: 'PCK curves', class: 'pck' })));
    if (!d.cases.length) return Promise.resolve();
    const viewer = caseViewer(d);
    const grid = el('div', { class: 'grid' });
    d.cases.forEach((c, i) => {
      const fig = el('figure', { class: 'case', id: `case-${i}`, tabindex: '0' });
      if (c.thumbnail) {
        const holder = el('div', { class: 'thumb' }, el('img', { src: c.thumbnail, alt: c.id }));
        const o = svg('svg', { viewBox: `-0.5 -0.5 ${c.thumbnail_side} ${c.thumbnail_side}` });
        if (c.gt2d) skeleton(o, c.gt2d, d.bones, '#22a06b', 1.2);
        if (c.pred2d) skeleton(o, c.pred2d, d.bones, '#6f5cf0', 1.2);
        holder.append(o);
        fig.append(holder);
      } else fig.append(el('div', { class: 'thumb none', text: 'no image' }));
      fig.append(el('figcaption', { text: `${i + 1}. ${c.id}: ${fmt(c.error, 1)} ${c.unit}` }));
      const open = () => {
        document.querySelectorAll('.case').forEach((x) => x.classList.toggle('selected', x === fig));
        viewer.show(c);
      };
      fig.addEventListener('click', open);
      fig.addEventListener('keydown', (e) => { if (e.key === 'Enter') open(); });
      grid.append(fig);
    });
    main.append(el('section', { class: 'worst' }, el('h2', { text: `The ${d.cases.length} worst cases` }), el('div', { class: 'split' }, grid, viewer.box)));
    viewer.show(d.cases[0]);
    document.getElementById('case-0').classList.add('selected');
    return Promise.resolve();
  }

  window.addEventListener('error', (e) => state.errors.push(String(e.message)));
  let run;
  try {
    run = data.kind === 'photo' ? photoPage(data) : evalPage(data);
  } catch (e) {
    run = Promise.reject(e);
  }
  run.then(() => {
    state.ready = true;
    document.body.dataset.ready = '1';
  }, (e) => {
    state.errors.push(String(e && e.message ? e.message : e));
    main.prepend(el('p', { class: 'error', text: `The page could not draw: ${e && e.message ? e.message : e}` }));
    console.error(e);
    document.body.dataset.ready = 'error';
  });
})();
