// The scene description turned into three.js objects, and their update from
// a WorldState. One object per body (userData.body = its id), one per
// static collider (userData.collider), plus the free particles, the links
// outside bodies and the avatars.

import * as THREE from 'three';

const KIND_COLOURS = {
  box: 0xc8874a, tetrahedron: 0xd0a24c, convex: 0xb7864f, pyramid: 0xc8874a, cubes: 0xc8874a,
  rope: 0xd9c27a, chain: 0xb0b0b0, cloth: 0x4a8fd9, ragdoll: 0xe0a890, balloon: 0xe05a5a,
  soft: 0x8fd36a, pile: 0x7fb0e0, sphere: 0x9bd36b,
};
const STATIC = 0x6b737c;
// Particles of no radius still get a dot this large (m).
const DOT = 0.04;

const sphereGeometry = new THREE.SphereGeometry(1, 16, 12);

function material(colour, options = {}) {
  return new THREE.MeshLambertMaterial({ color: colour, ...options });
}

// An InstancedMesh of spheres at `particles` (world indices), radius from the scene.
function spheres(scene, particles, colour) {
  const mesh = new THREE.InstancedMesh(sphereGeometry, material(colour), particles.length);
  mesh.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
  mesh.frustumCulled = false;
  const m = new THREE.Matrix4();
  const update = (pos) => {
    particles.forEach((p, k) => {
      const r = Math.max(scene.radius[p], DOT);
      m.makeScale(r, r, r).setPosition(pos[3 * p], pos[3 * p + 1], pos[3 * p + 2]);
      mesh.setMatrixAt(k, m);
    });
    mesh.instanceMatrix.needsUpdate = true;
  };
  return { object: mesh, update };
}

// Line segments between pairs of world particle indices.
function segments(pairs, colour) {
  const geometry = new THREE.BufferGeometry();
  const array = new Float32Array(pairs.length * 6);
  geometry.setAttribute('position', new THREE.BufferAttribute(array, 3).setUsage(THREE.DynamicDrawUsage));
  const lines = new THREE.LineSegments(geometry, new THREE.LineBasicMaterial({ color: colour }));
  lines.frustumCulled = false;
  const update = (pos) => {
    pairs.forEach(([a, b], k) => {
      array.set(pos.subarray(3 * a, 3 * a + 3), 6 * k);
      array.set(pos.subarray(3 * b, 3 * b + 3), 6 * k + 3);
    });
    geometry.attributes.position.needsUpdate = true;
  };
  return { object: lines, update };
}

// Triangles (world particle indices) as one flat-shaded mesh.
function surface(triangles, colour, doubleSided) {
  const geometry = new THREE.BufferGeometry();
  const array = new Float32Array(triangles.length * 9);
  geometry.setAttribute('position', new THREE.BufferAttribute(array, 3).setUsage(THREE.DynamicDrawUsage));
  const side = doubleSided ? THREE.DoubleSide : undefined;
  const mesh = new THREE.Mesh(geometry, material(colour, side ? { side } : {}));
  mesh.frustumCulled = false;
  const update = (pos) => {
    triangles.forEach((t, k) => {
      for (let c = 0; c < 3; c++) array.set(pos.subarray(3 * t[c], 3 * t[c] + 3), 9 * k + 3 * c);
    });
    geometry.attributes.position.needsUpdate = true;
    geometry.computeVertexNormals();
  };
  return { object: mesh, update };
}

function bodyObject(scene, body, linksOf) {
  const colour = KIND_COLOURS[body.kind] ?? 0xcccccc;
  if (body.faces.length > 0) {
    // A rigid hull: each face a fan of triangles over the body's particles.
    const triangles = [];
    for (const face of body.faces) {
      for (let k = 1; k + 1 < face.length; k++) {
        triangles.push([body.particles[face[0]], body.particles[face[k]], body.particles[face[k + 1]]]);
      }
    }
    return surface(triangles, colour, false);
  }
  const group = new THREE.Group();
  const parts = [];
  if (body.triangles.length > 0) parts.push(surface(body.triangles, colour, true));
  const links = linksOf(body);
  if (links.length > 0) parts.push(segments(links, body.kind === 'cloth' ? 0x2d5f96 : colour));
  const round = body.particles.filter((p) => scene.radius[p] > 0 || body.triangles.length === 0);
  if (round.length > 0 && body.kind !== 'cloth' && body.kind !== 'balloon') {
    parts.push(spheres(scene, round, colour));
  }
  for (const part of parts) group.add(part.object);
  return { object: group, update: (pos) => parts.forEach((part) => part.update(pos)) };
}

function v3(a) {
  return new THREE.Vector3(a[0], a[1], a[2]);
}

function colliderObject(c, size) {
  const mat = material(STATIC);
  switch (c.shape) {
    case 'plane': {
      const group = new THREE.Group();
      const extent = Math.max(20, 4 * size);
      const plane = new THREE.Mesh(new THREE.PlaneGeometry(extent, extent), material(0x3a4148, { side: THREE.DoubleSide }));
      const grid = new THREE.GridHelper(extent, Math.round(extent), 0x59636d, 0x474f57);
      grid.rotation.x = Math.PI / 2;
      grid.position.z = 0.002;
      plane.add(grid);
      plane.quaternion.setFromUnitVectors(new THREE.Vector3(0, 0, 1), v3(c.normal).normalize());
      group.add(plane);
      group.position.copy(v3(c.point));
      return group;
    }
    case 'box': {
      const [hx, hy, hz] = c.half_extents;
      const mesh = new THREE.Mesh(new THREE.BoxGeometry(2 * hx, 2 * hy, 2 * hz), mat);
      mesh.position.copy(v3(c.center));
      mesh.quaternion.set(c.rotation[0], c.rotation[1], c.rotation[2], c.rotation[3]);
      return mesh;
    }
    case 'capsule': {
      const a = v3(c.a);
      const b = v3(c.b);
      const length = a.distanceTo(b);
      const mesh = new THREE.Mesh(new THREE.CapsuleGeometry(c.radius, length, 6, 16), mat);
      mesh.position.copy(a).add(b).multiplyScalar(0.5);
      if (length > 0) mesh.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), b.clone().sub(a).normalize());
      return mesh;
    }
    case 'sphere': {
      const mesh = new THREE.Mesh(sphereGeometry, mat);
      mesh.scale.setScalar(c.radius);
      mesh.position.copy(v3(c.center));
      return mesh;
    }
    default:
      return new THREE.Group();
  }
}

// A player's colour from its client id: evenly spread hues.
export function playerColour(client) {
  return new THREE.Color().setHSL(((client * 0.618034) % 1 + 1) % 1, 0.75, 0.6);
}

// Avatars: one sphere instance per pool slot, hidden while parked.
function avatarObject(scene, state) {
  const a = scene.avatars;
  const geometry = new THREE.SphereGeometry(a.radius, 16, 12);
  const mesh = new THREE.InstancedMesh(geometry, material(0xffffff), a.count);
  mesh.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
  mesh.frustumCulled = false;
  mesh.userData.avatars = true;
  const m = new THREE.Matrix4();
  const hidden = new THREE.Matrix4().makeScale(0, 0, 0);
  const white = new THREE.Color(0xffffff);
  const colours = new Map();
  const update = (pos) => {
    for (let k = 0; k < a.count; k++) {
      const p = a.first + k;
      if (state.present[p]) {
        m.makeTranslation(pos[3 * p], pos[3 * p + 1], pos[3 * p + 2]);
        mesh.setMatrixAt(k, m);
      } else {
        mesh.setMatrixAt(k, hidden);
      }
      mesh.setColorAt(k, colours.get(p) ?? white);
    }
    mesh.instanceMatrix.needsUpdate = true;
    if (mesh.instanceColor) mesh.instanceColor.needsUpdate = true;
  };
  // The players' list names who plays which avatar.
  const setPlayers = (players) => {
    colours.clear();
    for (const player of players) colours.set(player.avatar, playerColour(player.client));
  };
  return { object: mesh, update, setPlayers };
}

// Builds every object of `scene` into `root` (a THREE.Group); returns
// { update(state), avatars } where avatars (if any) takes the players' list.
export function buildMeshes(scene, state, root) {
  const [lo, hi] = scene.bounds;
  const size = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1);
  scene.colliders.forEach((c, i) => {
    const object = colliderObject(c, size);
    object.userData.collider = i;
    root.add(object);
  });
  const inBody = new Uint8Array(scene.particle_count);
  for (const body of scene.bodies) for (const p of body.particles) inBody[p] = 1;
  const bodyLinks = new Map();
  const freeLinks = [];
  const owner = new Int32Array(scene.particle_count).fill(-1);
  scene.bodies.forEach((body, k) => body.particles.forEach((p) => { owner[p] = k; }));
  for (const [a, b] of scene.links) {
    if (owner[a] >= 0 && owner[a] === owner[b]) {
      const list = bodyLinks.get(owner[a]) ?? [];
      list.push([a, b]);
      bodyLinks.set(owner[a], list);
    } else {
      freeLinks.push([a, b]);
    }
  }
  const parts = [];
  scene.bodies.forEach((body, k) => {
    const part = bodyObject(scene, body, () => bodyLinks.get(k) ?? []);
    part.object.userData.body = body.id;
    part.object.userData.kind = body.kind;
    root.add(part.object);
    parts.push(part);
  });
  const free = [];
  for (let i = 0; i < scene.particle_count; i++) {
    if (!inBody[i] && !state.isAvatar(i)) free.push(i);
  }
  if (free.length > 0) {
    const part = spheres(scene, free, 0xd8d8d8);
    part.object.userData.particles = free.length;
    root.add(part.object);
    parts.push(part);
  }
  if (freeLinks.length > 0) {
    const part = segments(freeLinks, 0xd9c27a);
    root.add(part.object);
    parts.push(part);
  }
  let avatars = null;
  if (scene.avatars) {
    avatars = avatarObject(scene, state);
    root.add(avatars.object);
    parts.push(avatars);
  }
  return {
    update: () => parts.forEach((part) => part.update(state.positions)),
    avatars,
  };
}
