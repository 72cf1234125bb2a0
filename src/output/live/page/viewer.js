// The skelstream live view: reads the run's event stream (/events, one JSON
// object a message), keeps the newest frames, and draws one of them: its
// points, and its final skeleton if it has one, else its forward one.

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { LineSegments2 } from 'three/addons/lines/LineSegments2.js';
import { LineSegmentsGeometry } from 'three/addons/lines/LineSegmentsGeometry.js';
import { LineMaterial } from 'three/addons/lines/LineMaterial.js';

const COLOR = {
  background: 0x15171a,
  points: 0x8a8f98,
  forward: 0xff8c1a, // the live skeleton: orange, dashed
  final: 0x33b5ff,   // the final skeleton: blue, solid
};
// Sizes on screen, pixels.
const POINT_PX = 2;
const BONE_PX = 3;
const NODE_PX = 4;
const MARK_PX = 13;
const PLAY_FPS = 15;
// Frames over which frames/s and latency are averaged.
const RATE_WINDOW = 30;
// The camera: vertical field of view (degrees), where it looks from
// (front left, above), and its clipping planes as fractions and multiples
// of the first frame's size.
const FOV = 40;
const VIEW_FROM = [0.55, -1.5, 0.45];
const NEAR = 1 / 1000;
const FAR = 100;
// The forward skeleton's dashes, fractions of the first frame's size.
const DASH = 1 / 80;
const GAP = 1 / 160;
// Sprite texture size and its shapes' radius and ring width, texels.
const SPRITE = 64;
// After the server refused or closed the stream for good (a 503), try
// again after this long, ms.
const RECONNECT_MS = 2000;

// frame index -> { points, forward, final, error, arrived, latency }
const frames = new Map();
let keep = 300;    // frames kept: the server's `hello` says how many
let run = null;    // the run the page shows, from `hello`
let replay = false; // a finished run, sent all at once: no rate or latency
let shown = null;
let dirty = true;      // the shown frame's geometry must be rebuilt
let needsRender = true; // the picture must be drawn again
let playing = false;
let lastStep = 0;
let fitted = false;
let summary = null;
let connected = false;
let catchUps = 0;
// Frames that failed (a frame sent again, on a catch-up or a reconnection,
// counts once), and the last few errors' text by frame, for the panel.
let errorCount = 0;
const errors = new Map();
const ERRORS_LISTED = 8;
const arrivals = [];
const latencies = [];

const $ = (id) => document.getElementById(id);
const slider = $('slider');
const follow = $('follow');

// --- the scene ---------------------------------------------------------

const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
$('view').appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(COLOR.background);
const camera = new THREE.PerspectiveCamera(FOV, 1, NEAR, FAR);
camera.up.set(0, 0, 1);
const controls = new OrbitControls(camera, renderer.domElement);
controls.addEventListener('change', () => { needsRender = true; });

function sprite(draw) {
  const c = document.createElement('canvas');
  c.width = c.height = SPRITE;
  const g = c.getContext('2d');
  g.fillStyle = g.strokeStyle = '#fff';
  draw(g);
  const t = new THREE.CanvasTexture(c);
  t.colorSpace = THREE.SRGBColorSpace;
  return t;
}
const half = SPRITE / 2;
const disc = sprite((g) => { g.beginPath(); g.arc(half, half, half * 0.875, 0, 2 * Math.PI); g.fill(); });
const ring = sprite((g) => {
  g.lineWidth = SPRITE * 0.19;
  g.beginPath(); g.arc(half, half, half * 0.75, 0, 2 * Math.PI); g.stroke();
});

const cloud = new THREE.Points(new THREE.BufferGeometry(),
  new THREE.PointsMaterial({ color: COLOR.points, size: POINT_PX, sizeAttenuation: false }));
const finalMaterial = new LineMaterial({ color: COLOR.final, linewidth: BONE_PX });
const forwardMaterial = new LineMaterial({
  color: COLOR.forward, linewidth: BONE_PX, dashed: true, dashSize: 1, gapSize: 0.5,
});
const bones = new LineSegments2(new LineSegmentsGeometry(), finalMaterial);
const nodeMaterial = (size, map) => new THREE.PointsMaterial({
  size, map, vertexColors: true, sizeAttenuation: false, alphaTest: 0.5, depthTest: false,
});
const nodes = new THREE.Points(new THREE.BufferGeometry(), nodeMaterial(NODE_PX, disc));
const junctions = new THREE.Points(new THREE.BufferGeometry(), nodeMaterial(MARK_PX, null));
const ends = new THREE.Points(new THREE.BufferGeometry(), nodeMaterial(MARK_PX, ring));
for (const o of [cloud, bones, nodes, junctions, ends]) scene.add(o);
nodes.renderOrder = junctions.renderOrder = ends.renderOrder = 1;

function resize() {
  renderer.setSize(window.innerWidth, window.innerHeight);
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  for (const m of [finalMaterial, forwardMaterial]) m.resolution.set(window.innerWidth, window.innerHeight);
  dirty = true;
}
window.addEventListener('resize', resize);
resize();

// A colour that follows an id: hues spread by the golden ratio.
function idColor(id) {
  return new THREE.Color().setHSL((id * 0.6180339887) % 1, 0.8, 0.6);
}

function fit(points) {
  const box = new THREE.Box3().setFromBufferAttribute(new THREE.BufferAttribute(points, 3));
  const centre = box.getCenter(new THREE.Vector3());
  const size = box.getSize(new THREE.Vector3()).length() || 1;
  controls.target.copy(centre);
  // Far enough for the bounding sphere to fill the narrower field of view.
  const vfov = THREE.MathUtils.degToRad(camera.fov);
  const hfov = 2 * Math.atan(Math.tan(vfov / 2) * camera.aspect);
  const distance = (size / 2) / Math.sin(Math.min(vfov, hfov) / 2);
  camera.position.copy(centre).add(new THREE.Vector3(...VIEW_FROM).normalize().multiplyScalar(distance));
  camera.near = size * NEAR;
  camera.far = size * FAR;
  camera.updateProjectionMatrix();
  forwardMaterial.dashSize = size * DASH;
  forwardMaterial.gapSize = size * GAP;
  controls.update();
  fitted = true;
}

function setPositions(object, flat) {
  object.geometry.dispose();
  object.geometry = new THREE.BufferGeometry();
  object.geometry.setAttribute('position', new THREE.Float32BufferAttribute(flat, 3));
}

function setMarks(object, positions, colors) {
  setPositions(object, positions);
  object.geometry.setAttribute('color', new THREE.Float32BufferAttribute(colors, 3));
}

function drawSkeleton(s, stage) {
  const degree = new Array(s.nodes.length).fill(0);
  const line = [];
  for (const [a, b] of s.edges) {
    degree[a]++; degree[b]++;
    line.push(...s.nodes[a], ...s.nodes[b]);
  }
  bones.geometry.dispose();
  bones.geometry = new LineSegmentsGeometry().setPositions(line);
  bones.material = stage === 'final' ? finalMaterial : forwardMaterial;
  if (stage !== 'final') bones.computeLineDistances();
  bones.visible = line.length > 0;
  const part = { nodes: [[], []], junctions: [[], []], ends: [[], []] };
  s.nodes.forEach((p, i) => {
    const kind = degree[i] > 2 ? 'junctions' : degree[i] === 1 ? 'ends' : 'nodes';
    part[kind][0].push(...p);
    part[kind][1].push(...idColor(s.ids[i] ?? i).toArray());
  });
  setMarks(nodes, ...part.nodes);
  setMarks(junctions, ...part.junctions);
  setMarks(ends, ...part.ends);
}

function draw() {
  const f = frames.get(shown);
  if (!f) return;
  if (f.points) {
    if (!fitted) fit(f.points);
    setPositions(cloud, f.points);
  }
  const stage = f.final ? 'final' : f.forward ? 'forward' : null;
  if (stage) drawSkeleton(f[stage], stage);
  else {
    for (const o of [nodes, junctions, ends]) setPositions(o, []);
    bones.visible = false;
  }
  $('frame').textContent = `frame ${shown}` + (stage ? ` · ${stage}` : '')
    + (f[stage]?.key ? ' · key' : '') + (f.error ? ' · error' : '');
}

// --- the frames ----------------------------------------------------------

// A frame's record, made when its first message comes; the oldest frames
// (lowest numbers, as the server drops them) go beyond `keep`. `null` for a
// frame older than all kept ones when the store is full.
function entry(frame) {
  let f = frames.get(frame);
  if (!f) {
    if (frames.size >= keep && frame < oldest()) return null;
    f = {};
    frames.set(frame, f);
    while (frames.size > keep) frames.delete(oldest());
  }
  return f;
}

function newest() {
  let n = null;
  for (const k of frames.keys()) if (n === null || k > n) n = k;
  return n;
}

// The frame "follow the newest" shows: the newest with a skeleton (a frame's
// skeleton comes a few frames after its points), else the newest.
function newestDrawn() {
  let n = null;
  for (const [k, f] of frames) if ((f.final || f.forward) && (n === null || k > n)) n = k;
  return n ?? newest();
}

function oldest() {
  let n = null;
  for (const k of frames.keys()) if (n === null || k < n) n = k;
  return n;
}

function show(frame) {
  if (frame !== null && frame !== shown) { shown = frame; dirty = true; }
}

// Rates and latencies are measured on the server's clock (each message's
// `t`, seconds), so frames received late, on a catch-up, count as they came.
function take(m) {
  const f = m.frame === undefined ? null : entry(m.frame);
  if (m.frame !== undefined && !f) return;
  switch (m.type) {
    case 'hello':
      // Reconnected to another run on the same address: start afresh.
      if (run !== null && m.run !== run) location.reload();
      run = m.run;
      replay = m.replay === true;
      keep = m.keep_frames;
      break;
    case 'points': {
      if (f.arrived === undefined) {
        arrivals.push(m.t);
        if (arrivals.length > RATE_WINDOW) arrivals.shift();
      }
      f.points = new Float32Array(m.points.flat());
      f.arrived = m.t;
      break;
    }
    case 'skeleton': {
      f[m.stage] = m;
      if (f.arrived !== undefined && f.latency === undefined && m.stage !== 'initial') {
        f.latency = 1000 * (m.t - f.arrived);
        latencies.push(f.latency);
        if (latencies.length > RATE_WINDOW) latencies.shift();
      }
      break;
    }
    case 'error': {
      if (!f.error) errorCount++;
      f.error = m;
      errors.set(m.frame, `frame ${m.frame} ${m.source}: ${m.message}`);
      while (errors.size > ERRORS_LISTED) errors.delete(errors.keys().next().value);
      $('errors').textContent = [...errors.values()].join('\n');
      break;
    }
    case 'summary':
      summary = m;
      source.close();
      break;
    case 'catch_up':
      catchUps++;
      break;
  }
  if (m.frame === shown) dirty = true;
}

// --- the stream ----------------------------------------------------------

// EventSource reconnects by itself after a dropped connection, but not
// after a refusal (503: too many pages, or the run has ended).
let source = null;
function connect() {
  source = new EventSource('/events');
  source.onopen = () => { connected = true; };
  source.onerror = () => {
    connected = false;
    if (source.readyState === EventSource.CLOSED && !summary) setTimeout(connect, RECONNECT_MS);
  };
  source.onmessage = (e) => {
    try { take(JSON.parse(e.data)); } catch (err) { console.error('bad message', err); }
  };
}
connect();

// --- the controls --------------------------------------------------------

slider.addEventListener('input', () => {
  follow.checked = false;
  show(Number(slider.value));
});
follow.addEventListener('change', () => { if (follow.checked) playing = false; });
$('play').addEventListener('click', () => {
  playing = !playing;
  if (playing) {
    follow.checked = false;
    if (shown === newestDrawn()) show(oldest());
  }
});
window.addEventListener('keydown', (e) => {
  if (e.key === 'f' || e.key === 'F') { const f = frames.get(shown); if (f?.points) fit(f.points); dirty = true; }
  if (e.key === ' ') { $('play').click(); e.preventDefault(); }
});

function mean(xs) { return xs.reduce((a, b) => a + b, 0) / Math.max(xs.length, 1); }
function p95(xs) { const s = [...xs].sort((a, b) => a - b); return s[Math.floor(0.95 * (s.length - 1))] ?? 0; }

function statusLine() {
  const span = arrivals.length > 1 ? arrivals[arrivals.length - 1] - arrivals[0] : 0;
  const rate = span > 0 ? (arrivals.length - 1) / span : 0;
  const f = frames.get(shown);
  const stage = f?.final ? 'final' : f?.forward ? 'forward' : '–';
  const lines = [
    summary
      ? `run finished: ${summary.frames} frames, ${summary.errors} errors in ${summary.seconds.toFixed(1)} s`
      : connected ? 'receiving' : 'disconnected (retrying)',
    `frames ${frames.size} kept (${oldest() ?? '–'}–${newest() ?? '–'})`
      + (replay ? ' · a finished run' : ` · ${rate.toFixed(1)} frames/s`),
    replay ? 'latency –' : `latency ${mean(latencies).toFixed(0)} ms (95 %: ${p95(latencies).toFixed(0)} ms)`,
    `errors ${errorCount}` + (catchUps ? ` · caught up ${catchUps}×` : ''),
    `showing frame ${shown ?? '–'}: ${stage}` + (follow.checked ? ` (newest read: ${newest() ?? '–'})` : ''),
  ];
  const text = lines.join('\n');
  if ($('status').textContent !== text) $('status').textContent = text;
  const label = playing ? 'pause' : 'play';
  if ($('play').textContent !== label) $('play').textContent = label;
}

function tick(t) {
  requestAnimationFrame(tick);
  if (playing && t - lastStep > 1000 / PLAY_FPS) {
    lastStep = t;
    const keys = [...frames.keys()].sort((a, b) => a - b);
    const next = keys.find((k) => k > shown);
    if (next === undefined) { playing = false; follow.checked = true; } else show(next);
  }
  if (follow.checked) show(newestDrawn());
  const lo = oldest(), hi = newest();
  if (lo !== null) { slider.min = lo; slider.max = hi; slider.value = shown ?? hi; }
  // Drawn only when something changed: a browser on the capture machine
  // should leave its cores to the run.
  if (dirty) {
    draw();
    dirty = false;
    needsRender = true;
  }
  if (needsRender) {
    renderer.render(scene, camera);
    needsRender = false;
  }
  statusLine();
}
requestAnimationFrame(tick);
