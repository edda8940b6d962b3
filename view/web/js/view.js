// The 3D view: renderer, lights, an orbit camera framed on the scene's
// bounds, the meshes, and the avatars' name labels. Renders on demand (when
// a frame arrived or the camera moved), so a still scene costs nothing.

import * as THREE from 'three';
import { OrbitControls } from 'three';
import { buildMeshes } from './meshes.js';
import { WorldState } from './world.js';

const MAX_LABELS = 64;

export class View {
  constructor(canvas, labels, scene, options) {
    this.description = scene;
    this.state = new WorldState(scene);
    this.labels = labels;
    this.options = options;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: !options.still, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(1);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x1d2126);
    this.scene.add(new THREE.HemisphereLight(0xdfe8f0, 0x3a3028, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.8);
    sun.position.set(0.45, 1, 0.3);
    this.scene.add(sun);
    this.root = new THREE.Group();
    this.scene.add(this.root);
    this.meshes = buildMeshes(scene, this.state, this.root);
    const [lo, hi] = scene.bounds;
    const centre = new THREE.Vector3((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
    const radius = Math.max(0.5, new THREE.Vector3(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]).length() / 2);
    this.camera = new THREE.PerspectiveCamera(45, 1, radius / 100, radius * 100);
    const distance = radius / Math.sin((45 / 2) * Math.PI / 180) * 0.85;
    // Look across the thinner horizontal extent: a flag or a bridge in the
    // x-y plane is seen face on.
    const thinZ = hi[2] - lo[2] <= hi[0] - lo[0];
    const direction = thinZ ? new THREE.Vector3(0.45, 0.5, 1) : new THREE.Vector3(1, 0.5, 0.45);
    this.camera.position.copy(centre).add(direction.normalize().multiplyScalar(distance));
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.target.copy(centre);
    this.controls.update();
    this.controls.addEventListener('change', () => this.requestRender());
    this.players = [];
    this.dirty = true;
    this.rendered = 0;
    window.addEventListener('resize', () => this.resize());
    this.resize();
    const loop = () => {
      if (this.dirty) this.render();
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  resize() {
    const canvas = this.renderer.domElement;
    const w = canvas.clientWidth || window.innerWidth;
    const h = canvas.clientHeight || window.innerHeight;
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / Math.max(h, 1);
    this.camera.updateProjectionMatrix();
    this.requestRender();
  }

  requestRender() {
    this.dirty = true;
  }

  show(frame) {
    this.state.apply(frame);
    this.meshes.update();
    this.requestRender();
  }

  setPlayers(players) {
    this.players = players;
    if (this.meshes.avatars) this.meshes.avatars.setPlayers(players);
    this.meshes.update();
    this.requestRender();
  }

  render() {
    this.dirty = false;
    // What this picture shows, for tests that compare pictures with places
    // (the state may move on before the picture reaches the screen).
    this.drawn = { positions: this.state.positions.slice(), present: this.state.present.slice() };
    this.renderer.render(this.scene, this.camera);
    this.placeLabels();
    this.rendered += 1;
  }

  // Screen position (CSS pixels from the canvas's top left) of a world point.
  project(x, y, z) {
    const v = new THREE.Vector3(x, y, z).project(this.camera);
    const canvas = this.renderer.domElement;
    return [(v.x + 1) / 2 * canvas.clientWidth, (1 - v.y) / 2 * canvas.clientHeight, v.z];
  }

  placeLabels() {
    if (!this.labels || this.options.overlays === false) return;
    const pos = this.state.positions;
    const shown = this.players.filter((p) => this.state.present[p.avatar]).slice(0, MAX_LABELS);
    while (this.labels.children.length < shown.length) this.labels.appendChild(document.createElement('div'));
    const head = this.description.avatars ? this.description.avatars.radius + 0.15 : 0.5;
    [...this.labels.children].forEach((label, k) => {
      const player = shown[k];
      if (!player) {
        label.classList.add('hidden');
        return;
      }
      const p = player.avatar;
      const [sx, sy, depth] = this.project(pos[3 * p], pos[3 * p + 1] + head, pos[3 * p + 2]);
      label.classList.toggle('hidden', depth > 1);
      label.textContent = player.name;
      label.style.left = `${sx}px`;
      label.style.top = `${sy}px`;
    });
  }
}
