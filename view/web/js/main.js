// The viewer page: asks the server what it serves (`/view.json`: a live
// world or a replay), builds the view, and feeds it frames. Query options:
// `at=SECONDS` (a replay: stop at that time), `overlays=0` (the picture
// alone), `rate=HZ` (live frames per second asked for).
//
// `window.quiver` is what tests and screenshots read: the three.js scene
// and camera, frames received, `ready` once the first frame is drawn, and
// `project(x, y, z)`, a world point's place on the screen.

import { View } from './view.js';
import { Overlay } from './overlay.js';
import { Replay } from './replay.js';
import { connectLive } from './live.js';
import { splitFrames } from './frames.js';

const params = new URLSearchParams(location.search);
const options = {
  at: params.has('at') ? Number(params.get('at')) : undefined,
  overlays: params.get('overlays') !== '0',
  rate: params.has('rate') ? Number(params.get('rate')) : undefined,
};
const quiver = { framesReceived: 0, ready: false, mode: null, view: null, feed: null };
window.quiver = quiver;

if (!options.overlays) {
  document.getElementById('overlay').classList.add('hidden');
  document.getElementById('labels').classList.add('hidden');
}

function start(scene) {
  const view = new View(document.getElementById('view'), document.getElementById('labels'), scene, options);
  quiver.view = view;
  quiver.scene = view.scene;
  quiver.camera = view.camera;
  quiver.project = (x, y, z) => view.project(x, y, z);
  document.getElementById('title').textContent = `quiver: ${scene.name}`;
  return view;
}

function shown(view, frame) {
  quiver.framesReceived += 1;
  view.show(frame);
  quiver.tick = frame.tick;
  quiver.time = frame.time;
  if (!quiver.ready) {
    // Ready once a frame has reached the screen.
    requestAnimationFrame(() => requestAnimationFrame(() => {
      quiver.ready = true;
      document.title = 'quiver: ready';
    }));
  }
}

async function fetchOk(path) {
  const response = await fetch(path);
  if (!response.ok) throw new Error(`${path}: HTTP ${response.status}`);
  return response;
}

async function replay() {
  const [scene, frames] = await Promise.all([
    fetchOk('/replay/scene.json').then((r) => r.json()),
    fetchOk('/replay/frames.bin').then((r) => r.arrayBuffer()).then(splitFrames),
  ]);
  const view = start(scene);
  const overlay = new Overlay(view, () => {});
  overlay.status(`replay: ${frames.length} frames, ${frames.length ? frames[frames.length - 1].time.toFixed(2) : 0} s`);
  const wrapped = { show: (frame) => shown(view, frame) };
  quiver.replay = new Replay(wrapped, frames, options);
}

function live() {
  let view = null;
  let overlay = null;
  const feed = connectLive(options, {
    status: (line) => { document.getElementById('status').textContent = line; },
    scene: (message) => {
      view = start(message.scene);
      overlay = new Overlay(view, (client) => feed.follow(client));
      overlay.status(`live: ${message.tick_hz} Hz, snapshots ${message.snapshot_hz} Hz`);
    },
    frame: (frame) => { if (view) shown(view, frame); },
    stats: (stats) => { if (overlay) overlay.stats(stats); },
    feed: (f) => {
      quiver.feed = f;
      if (overlay) overlay.status(`live: ${f.rate} frames/s asked, ${f.sent} sent, ${f.dropped} dropped`);
    },
  });
}

async function main() {
  const what = await fetchOk('/view.json').then((r) => r.json());
  quiver.mode = what.mode;
  if (what.mode === 'replay') await replay(); else live();
}

main().catch((e) => {
  document.getElementById('status').textContent = `error: ${e.message}`;
  console.error(e);
});
