// Where every particle of the described scene is now: immovable ones from
// the description, the rest from the latest frame (rigid bodies placed by
// their pose and rest offsets). Avatars count as present only while a frame
// carries them (a parked avatar is immovable and sent in no frame).

import { eachBody, eachParticle } from './frames.js';

export class WorldState {
  constructor(scene) {
    this.scene = scene;
    const n = scene.particle_count;
    this.positions = new Float32Array(3 * n);
    this.present = new Uint8Array(n);
    for (const [i, p] of scene.fixed) {
      this.positions.set(p, 3 * i);
      this.present[i] = 1;
    }
    this.rigid = new Map();
    for (const body of scene.bodies) {
      if (body.rest) this.rigid.set(body.id, body);
    }
    const avatars = scene.avatars;
    this.avatarFirst = avatars ? avatars.first : n;
    this.avatarEnd = avatars ? avatars.first + avatars.count : n;
    this.tick = 0;
    this.time = 0;
    this.sequence = -1;
  }

  isAvatar(i) {
    return i >= this.avatarFirst && i < this.avatarEnd;
  }

  apply(frame) {
    const step = this.scene.position_step;
    const pos = this.positions;
    const n = this.scene.particle_count;
    for (let i = this.avatarFirst; i < this.avatarEnd; i++) this.present[i] = 0;
    eachBody(frame, step, (id, x, y, z, qx, qy, qz, qw) => {
      const body = this.rigid.get(id);
      if (!body) return;
      body.particles.forEach((p, k) => {
        if (p >= n) return;
        const [rx, ry, rz] = body.rest[k];
        // v' = v + 2 w (q × v) + 2 q × (q × v), with q the vector part.
        const tx = 2 * (qy * rz - qz * ry);
        const ty = 2 * (qz * rx - qx * rz);
        const tz = 2 * (qx * ry - qy * rx);
        pos[3 * p] = x + rx + qw * tx + (qy * tz - qz * ty);
        pos[3 * p + 1] = y + ry + qw * ty + (qz * tx - qx * tz);
        pos[3 * p + 2] = z + rz + qw * tz + (qx * ty - qy * tx);
        this.present[p] = 1;
      });
    });
    eachParticle(frame, step, (i, x, y, z) => {
      if (i >= n) return;
      pos[3 * i] = x;
      pos[3 * i + 1] = y;
      pos[3 * i + 2] = z;
      this.present[i] = 1;
    });
    this.tick = frame.tick;
    this.time = frame.time;
    this.sequence = frame.sequence;
  }
}
