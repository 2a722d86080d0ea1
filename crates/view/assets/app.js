// The page of `ggflow view`: BVH motion as lit 3-D figures, driven by the audio clock, with the
// gesture lane and the pitch lane beneath; or a live run's stream over its WebSocket.
import * as T from '/vendor.js';

const $ = (id) => document.getElementById(id);
const status = (text, isError = false) => {
  $('status').textContent = text;
  $('status').className = isError ? 'error' : '';
};

// ---------------------------------------------------------------- clock
// The audio element is the clock when there is audio, so motion and speech never drift: every
// frame the figures are posed at `audio.currentTime`. Without audio a wall clock stands in.
class Clock {
  constructor(audio) {
    this.audio = audio;
    this.duration = 0;
    this.rate = 1;
    this.playing = false;
    this.base = 0; // wall-clock mode: media time at `since`
    this.since = 0;
  }
  now() {
    if (this.audio) return this.audio.currentTime;
    if (!this.playing) return this.base;
    const t = this.base + ((performance.now() - this.since) / 1000) * this.rate;
    if (t >= this.duration) {
      this.playing = false;
      this.base = this.duration;
      return this.duration;
    }
    return t;
  }
  async play() {
    if (this.now() >= this.duration - 1e-3) this.seek(0);
    if (this.audio) {
      await this.audio.play();
    } else {
      this.since = performance.now();
      this.playing = true;
    }
  }
  pause() {
    if (this.audio) this.audio.pause();
    else {
      this.base = this.now();
      this.playing = false;
    }
  }
  isPlaying() {
    return this.audio ? !this.audio.paused && !this.audio.ended : this.playing;
  }
  seek(t) {
    t = Math.max(0, Math.min(this.duration, t));
    if (this.audio) this.audio.currentTime = t;
    else {
      this.base = t;
      this.since = performance.now();
    }
  }
  setRate(r) {
    this.base = this.now();
    this.since = performance.now();
    this.rate = r;
    if (this.audio) this.audio.playbackRate = r;
  }
}

// ---------------------------------------------------------------- figures
const COLOURS = [0xd9dde3, 0x7fb2e5, 0xe5b27f, 0x9fd39a, 0xd99ad3];
const UP = new T.Vector3(0, 1, 0);

// One skeleton drawn as limbs (cylinders between joints) and joints (spheres). The bones are
// posed by three.js (BVHLoader's skeleton, an AnimationMixer for a file); the meshes follow the
// bones' world positions, so any skeleton works, End Sites included (BVHLoader makes them bones).
class Figure {
  constructor(scene, skeleton, clip, colour, name) {
    this.name = name;
    this.skeleton = skeleton;
    this.clip = clip;
    this.holder = new T.Group();
    this.holder.skeleton = skeleton; // the mixer's tracks bind to `.bones[...]`
    this.holder.add(skeleton.bones[0]);
    scene.add(this.holder);
    if (clip) {
      this.mixer = new T.AnimationMixer(this.holder);
      this.mixer.clipAction(clip).play();
    }
    this.material = new T.MeshStandardMaterial({ color: colour, roughness: 0.55, metalness: 0.05 });
    this.limbGeometry = new T.CylinderGeometry(1, 1, 1, 12, 1);
    this.jointGeometry = new T.SphereGeometry(1, 16, 12);
    this.limbs = [];
    this.joints = [];
    for (const bone of skeleton.bones) {
      const joint = new T.Mesh(this.jointGeometry, this.material);
      joint.castShadow = true;
      scene.add(joint);
      this.joints.push({ bone, mesh: joint });
      if (bone.parent && bone.parent.isBone) {
        const limb = new T.Mesh(this.limbGeometry, this.material);
        limb.castShadow = true;
        scene.add(limb);
        this.limbs.push({ bone, parent: bone.parent, mesh: limb });
      }
    }
    this.radius = 1;
    this.a = new T.Vector3();
    this.b = new T.Vector3();
  }
  pose(t) {
    if (this.mixer) this.mixer.setTime(Math.min(t, this.clip.duration));
    this.holder.updateMatrixWorld(true);
  }
  // World-space box of the joints as posed now.
  box() {
    const box = new T.Box3();
    for (const { bone } of this.joints) box.expandByPoint(bone.getWorldPosition(this.a));
    return box;
  }
  // The lowest world height of a foot, toe or ankle joint (or an End Site below one), or null.
  lowestFoot() {
    const isFoot = (b) => b && /foot|toe|ankle/i.test(b.name);
    let lowest = null;
    for (const { bone } of this.joints) {
      if (!isFoot(bone) && !(bone.name === 'ENDSITE' && isFoot(bone.parent))) continue;
      const y = bone.getWorldPosition(this.a).y;
      lowest = lowest === null ? y : Math.min(lowest, y);
    }
    return lowest;
  }
  setSize(height) {
    this.radius = height * 0.016;
    this.head = height * 0.055;
  }
  draw() {
    for (const { bone, mesh } of this.joints) {
      bone.getWorldPosition(mesh.position);
      const r = /head/i.test(bone.name) && !/top|end/i.test(bone.name) ? this.head : this.radius * 1.25;
      mesh.scale.setScalar(bone.name === 'ENDSITE' ? this.radius : r);
    }
    for (const { bone, parent, mesh } of this.limbs) {
      parent.getWorldPosition(this.a);
      bone.getWorldPosition(this.b);
      const length = this.a.distanceTo(this.b);
      mesh.visible = length > 1e-9;
      if (!mesh.visible) continue;
      mesh.position.addVectors(this.a, this.b).multiplyScalar(0.5);
      this.b.sub(this.a).normalize();
      mesh.quaternion.setFromUnitVectors(UP, this.b);
      mesh.scale.set(this.radius, length, this.radius);
    }
  }
}

// ---------------------------------------------------------------- scene
const canvas = $('scene');
const renderer = new T.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.shadowMap.enabled = true;
renderer.shadowMap.type = T.PCFSoftShadowMap;
const scene = new T.Scene();
scene.background = new T.Color(0x2b3138);
const camera = new T.PerspectiveCamera(35, 1, 0.01, 1000);
const controls = makeControls();
scene.add(new T.HemisphereLight(0xe8eef5, 0x3a3128, 1.6));
const sun = new T.DirectionalLight(0xffffff, 2.2);
sun.castShadow = true;
sun.shadow.mapSize.set(2048, 2048);
scene.add(sun, sun.target);
let floor = null;
let grid = null;
const figures = [];

function makeControls() {
  const c = new T.OrbitControls(camera, canvas);
  c.enableDamping = true;
  return c;
}

function resize() {
  const { clientWidth: w, clientHeight: h } = canvas;
  if (canvas.width !== Math.floor(w * renderer.getPixelRatio()) || canvas.height !== Math.floor(h * renderer.getPixelRatio())) {
    renderer.setSize(w, h, false);
    camera.aspect = w / Math.max(1, h);
    camera.updateProjectionMatrix();
  }
}

// Places the figures side by side, then the floor, the light and the camera around them, all in
// proportion to the skeleton's own size: cm, m or inches frame alike.
function frame() {
  const boxes = figures.map((f) => {
    f.pose(0);
    return f.box();
  });
  const size = new T.Vector3();
  const height = Math.max(...boxes.map((b) => b.getSize(size).y), 1e-6);
  let x = 0;
  figures.forEach((f, i) => {
    const b = boxes[i];
    const centre = b.getCenter(new T.Vector3());
    const width = Math.max(b.getSize(size).x, height * 0.45);
    if (i > 0) x += width * 0.6;
    f.holder.position.x = x - centre.x;
    f.holder.position.z = -centre.z;
    x += width * 0.6 + height * 0.15;
    f.setSize(height);
    f.pose(0);
  });
  const all = new T.Box3();
  figures.forEach((f) => all.union(f.box()));
  const extent = all.getSize(new T.Vector3());
  const centre = all.getCenter(new T.Vector3());
  const span = Math.max(extent.x, extent.y, extent.z);
  // The floor is under the feet (their lowest joint, End Sites included) where the skeleton has
  // feet; an upper-body skeleton stands above BVH's floor, y = 0.
  const feet = figures.map((f) => f.lowestFoot()).filter((y) => y !== null);
  const ground = feet.length ? Math.min(...feet) : all.min.y > 0 && all.min.y < span * 2 ? 0 : all.min.y;
  if (floor) scene.remove(floor, grid);
  floor = new T.Mesh(new T.PlaneGeometry(span * 12, span * 12), new T.MeshStandardMaterial({ color: 0x3b424b, roughness: 0.95 }));
  floor.rotation.x = -Math.PI / 2;
  floor.position.y = ground;
  floor.receiveShadow = true;
  grid = new T.GridHelper(span * 12, 48, 0x59626e, 0x49515b);
  grid.position.y = ground + span * 1e-4;
  scene.add(floor, grid);
  sun.position.set(centre.x + span, ground + span * 2.5, centre.z + span * 1.5);
  sun.target.position.copy(centre);
  const s = sun.shadow.camera;
  s.left = s.bottom = -span * 1.5;
  s.right = s.top = span * 1.5;
  s.near = span * 0.1;
  s.far = span * 8;
  s.updateProjectionMatrix();
  const fit = Math.max(extent.y, extent.x / Math.max(camera.aspect, 0.5)) * 0.6;
  const distance = fit / Math.tan(T.MathUtils.degToRad(camera.fov / 2)) + extent.z;
  camera.near = span * 0.01;
  camera.far = span * 100;
  camera.position.set(centre.x, centre.y + extent.y * 0.1, centre.z + distance);
  camera.updateProjectionMatrix();
  controls.target.copy(centre);
  controls.update();
}

function drawLabels() {
  const box = $('labels');
  if (figures.length < 2) return;
  if (box.children.length !== figures.length) {
    box.replaceChildren(...figures.map((f) => Object.assign(document.createElement('div'), { textContent: f.name })));
  }
  const p = new T.Vector3();
  figures.forEach((f, i) => {
    const b = f.box();
    b.getCenter(p);
    p.y = b.max.y;
    p.project(camera);
    const el = box.children[i];
    el.style.left = `${((p.x + 1) / 2) * canvas.clientWidth}px`;
    el.style.top = `${Math.max(0, ((1 - p.y) / 2) * canvas.clientHeight - 28)}px`;
  });
}

// ---------------------------------------------------------------- lanes
const lane = $('lane');
const pitchCanvas = $('pitch');
const tooltip = $('tooltip');
let gestures = [];
let pitch = null;
let windowStart = 0;
let windowEnd = 1;

const fmt = (v) => (v === null || v === undefined ? '  –  ' : Number(v).toFixed(2).padStart(5));
function describe(g) {
  const lines = [
    `${g.take ?? '?'} · stroke ${g.stroke_id ?? '?'}${g.speaker ? ` · ${g.speaker}` : ''}`,
    `placed ${g.start_s.toFixed(2)}–${g.end_s.toFixed(2)} s, slot ${g.slot ? `${g.slot.start_s.toFixed(2)}–${g.slot.end_s.toFixed(2)} s, peak ${g.slot.anchor_s.toFixed(2)} s` : '–'}`,
  ];
  const names = new Set();
  for (const side of ['left', 'right']) {
    for (const src of [g.predicted?.[side], g.matched?.[side]]) if (src) Object.keys(src).forEach((k) => names.add(k));
  }
  if (names.size) {
    lines.push('', `${'parameter'.padEnd(28)} predicted  matched`);
    for (const side of ['left', 'right']) {
      for (const k of names) {
        lines.push(`${`${side} ${k}`.padEnd(28)}   ${fmt(g.predicted?.[side]?.[k])}    ${fmt(g.matched?.[side]?.[k])}`);
      }
    }
  }
  return lines.join('\n');
}

function addGesture(g) {
  const el = document.createElement('div');
  el.className = 'gesture';
  el.dataset.start = g.start_s;
  el.dataset.end = g.end_s;
  el.addEventListener('mousemove', (e) => {
    tooltip.textContent = describe(g);
    tooltip.style.display = 'block';
    const host = $('lanes').getBoundingClientRect();
    tooltip.style.left = `${Math.min(e.clientX - host.left + 12, host.width - tooltip.offsetWidth - 4)}px`;
    tooltip.style.top = `${-tooltip.offsetHeight - 6 + (e.clientY - host.top)}px`;
  });
  el.addEventListener('mouseleave', () => (tooltip.style.display = 'none'));
  lane.appendChild(el);
  gestures.push({ g, el });
  $('gesture-count').textContent = `(${gestures.length})`;
}

function layoutLane(now) {
  const span = Math.max(1e-6, windowEnd - windowStart);
  for (const { g, el } of gestures) {
    el.style.left = `${((g.start_s - windowStart) / span) * 100}%`;
    el.style.width = `${((g.end_s - g.start_s) / span) * 100}%`;
    el.classList.toggle('active', now >= g.start_s && now < g.end_s);
  }
}

function drawPitch() {
  const ctx = pitchCanvas.getContext('2d');
  const w = (pitchCanvas.width = pitchCanvas.clientWidth * devicePixelRatio);
  const h = (pitchCanvas.height = pitchCanvas.clientHeight * devicePixelRatio);
  ctx.clearRect(0, 0, w, h);
  const span = Math.max(1e-6, windowEnd - windowStart);
  const X = (t) => ((t - windowStart) / span) * w;
  // The slots the gesture timing made (every one, placed or not); live, those of the gestures.
  const slots = pitch ? pitch.slots : gestures.map(({ g }) => g.slot).filter(Boolean);
  ctx.fillStyle = '#4f8fd633';
  for (const s of slots) ctx.fillRect(X(s.start_s), 0, X(s.end_s) - X(s.start_s), h);
  if (!pitch) return;
  const voiced = pitch.f0.filter((v) => v > 0);
  const lo = Math.min(...voiced, 75) * 0.9;
  const hi = Math.max(...voiced, 300) * 1.05;
  const Y = (hz) => h - ((hz - lo) / (hi - lo)) * h;
  ctx.strokeStyle = '#9fd39a';
  ctx.lineWidth = 1.5 * devicePixelRatio;
  ctx.beginPath();
  let down = false;
  pitch.f0.forEach((hz, i) => {
    const t = i * pitch.step_s;
    if (hz <= 0 || t < windowStart || t > windowEnd) {
      down = false;
      return;
    }
    if (down) ctx.lineTo(X(t), Y(hz));
    else ctx.moveTo(X(t), Y(hz));
    down = true;
  });
  ctx.stroke();
  ctx.fillStyle = '#ff7043';
  for (const p of pitch.peaks) {
    ctx.beginPath();
    ctx.arc(X(p.t), Y(p.hz), 3 * devicePixelRatio, 0, 2 * Math.PI);
    ctx.fill();
  }
}

function seekFromLane(e) {
  const r = e.currentTarget.getBoundingClientRect();
  clock.seek(windowStart + ((e.clientX - r.left) / r.width) * (windowEnd - windowStart));
}
lane.addEventListener('click', seekFromLane);
pitchCanvas.addEventListener('click', seekFromLane);

// ---------------------------------------------------------------- controls
const audio = $('audio');
let clock = new Clock(null);
let live = null;

$('play').addEventListener('click', async () => {
  try {
    if (clock.isPlaying()) clock.pause();
    else await clock.play();
  } catch (e) {
    status(`cannot play: ${e.message}`, true);
  }
});
$('scrub').addEventListener('input', (e) => clock.seek((e.target.value / 1000) * clock.duration));
$('speed').addEventListener('change', (e) => clock.setRate(Number(e.target.value)));

let lastPitchDraw = -1;
function tick() {
  resize();
  const t = live ? live.latest : clock.now();
  for (const f of figures) {
    if (!live) f.pose(t);
    f.draw();
  }
  controls.update();
  renderer.render(scene, camera);
  drawLabels();
  if (live) {
    windowEnd = Math.max(15, live.latest);
    windowStart = windowEnd - 15;
  }
  layoutLane(t);
  if (live || lastPitchDraw !== pitchCanvas.clientWidth) {
    drawPitch();
    lastPitchDraw = pitchCanvas.clientWidth;
  }
  const frac = (t - windowStart) / Math.max(1e-6, windowEnd - windowStart);
  const box = $('lanes').getBoundingClientRect();
  $('playhead').style.left = `${10 + frac * (box.width - 20)}px`;
  if (!live) {
    $('scrub').value = String(Math.round((t / Math.max(1e-6, clock.duration)) * 1000));
    $('play').textContent = clock.isPlaying() ? '❚❚ pause' : '▶ play';
  }
  $('clock').textContent = `${t.toFixed(2)} / ${(live ? live.latest : clock.duration).toFixed(2)} s`;
  requestAnimationFrame(tick);
}

// ---------------------------------------------------------------- live
// The live run's messages (docs/live.md): `skeleton` builds the rig from its BVH hierarchy,
// `pose` sets each joint's channels, `gesture` goes on the lane, `end` says the run is over.
function applyPose(rig, msg) {
  const q = new T.Quaternion();
  const axis = { Xrotation: new T.Vector3(1, 0, 0), Yrotation: new T.Vector3(0, 1, 0), Zrotation: new T.Vector3(0, 0, 1) };
  rig.joints.forEach((joint, i) => {
    const bone = rig.bones[i];
    if (!bone) return;
    const values = msg.rotations[i] || [];
    bone.quaternion.identity();
    let k = 0;
    for (const ch of joint.channels) {
      if (!axis[ch]) continue;
      q.setFromAxisAngle(axis[ch], T.MathUtils.degToRad(values[k++] ?? 0));
      bone.quaternion.multiply(q);
    }
    if (i === 0 && msg.root) bone.position.fromArray(msg.root);
    else if (msg.positions && msg.positions[String(i)]) bone.position.fromArray(msg.positions[String(i)]);
  });
  rig.figure.holder.updateMatrixWorld(true);
}

function startLive(url) {
  live = { latest: 0, rig: null };
  $('controls').style.display = 'none';
  status(`live: connecting to ${url}`);
  const ws = new WebSocket(url);
  ws.onopen = () => status(`live: ${url}`);
  ws.onerror = () => status(`live: cannot reach ${url}`, true);
  ws.onclose = () => status(`live: ${url} closed`);
  ws.onmessage = (e) => {
    const msg = JSON.parse(e.data);
    if (msg.type === 'skeleton') {
      const channels = msg.joints.reduce((n, j) => n + j.channels.length, 0);
      const text = `${msg.hierarchy}MOTION\nFrames: 1\nFrame Time: ${1 / msg.fps}\n${new Array(channels).fill(0).join(' ')}\n`;
      const { skeleton } = new T.BVHLoader().parse(text);
      figures.forEach((f) => scene.remove(f.holder));
      figures.length = 0;
      const figure = new Figure(scene, skeleton, null, COLOURS[0], 'live');
      figures.push(figure);
      const byName = new Map(skeleton.bones.filter((b) => b.name !== 'ENDSITE').map((b) => [b.name, b]));
      live.rig = { joints: msg.joints, bones: msg.joints.map((j) => byName.get(j.name)), figure };
      frame();
    } else if (msg.type === 'pose' && live.rig) {
      applyPose(live.rig, msg);
      live.latest = msg.t;
      live.poses = (live.poses || 0) + 1;
      document.body.dataset.poses = live.poses;
    } else if (msg.type === 'gesture') {
      addGesture(msg);
    } else if (msg.type === 'end') {
      status(`live: ended after ${msg.frames} frames, ${msg.gestures} gestures${msg.dropped_poses ? `, ${msg.dropped_poses} poses dropped` : ''}`);
    }
  };
}

// ---------------------------------------------------------------- start
async function fetchOk(url, how) {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`${url}: ${r.status}`);
  return how === 'json' ? r.json() : how === 'blob' ? r.blob() : r.text();
}

async function start() {
  const session = await fetchOk('/session', 'json');
  const params = new URLSearchParams(location.search);
  const liveUrl = params.get('live') || session.live;
  if (session.timeline) (await fetchOk(session.timeline, 'json')).gestures.forEach(addGesture);
  if (session.pitch) pitch = await fetchOk(session.pitch, 'json');
  if (liveUrl) {
    startLive(liveUrl);
    document.body.dataset.ready = 'true';
    requestAnimationFrame(tick);
    return;
  }
  const loader = new T.BVHLoader();
  let duration = 0;
  for (const [i, m] of session.motions.entries()) {
    const { skeleton, clip } = loader.parse(await fetchOk(m.url, 'text'));
    figures.push(new Figure(scene, skeleton, clip, COLOURS[i % COLOURS.length], m.name));
    duration = Math.max(duration, clip.duration);
  }
  if (session.audio) {
    audio.src = URL.createObjectURL(await fetchOk(session.audio, 'blob'));
    await new Promise((ok, fail) => {
      audio.addEventListener('loadedmetadata', ok, { once: true });
      audio.addEventListener('error', () => fail(new Error('the audio does not play in this browser')), { once: true });
    });
    duration = Math.max(duration, audio.duration);
    clock = new Clock(audio);
  }
  if (pitch) duration = Math.max(duration, pitch.duration_s);
  clock.duration = duration;
  windowStart = 0;
  windowEnd = Math.max(duration, 1e-3);
  resize();
  frame();
  status(session.motions.map((m) => m.name).join(' · '));
  document.body.dataset.ready = 'true';
  requestAnimationFrame(tick);
}

start().catch((e) => {
  status(String(e.message || e), true);
  console.error(e);
});
