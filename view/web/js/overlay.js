// The panel a person watches by: tick rate and tick time, the players with
// their snapshot kbit/s, the dt-change corrections as they happen, and for
// one chosen player (click its row) its interest radius, drawn round its
// avatar, and what it was last sent.

import * as THREE from 'three';

const el = (id) => document.getElementById(id);

function text(tag, content) {
  const node = document.createElement(tag);
  node.textContent = content;
  return node;
}

export class Overlay {
  constructor(view, onFollow) {
    this.view = view;
    this.onFollow = onFollow;
    this.followed = null;
    this.ring = new THREE.Line(
      new THREE.BufferGeometry().setFromPoints(
        Array.from({ length: 65 }, (_, k) => new THREE.Vector3(Math.cos(k / 32 * Math.PI), 0, Math.sin(k / 32 * Math.PI))),
      ),
      new THREE.LineBasicMaterial({ color: 0xffd84a }),
    );
    this.ring.visible = false;
    view.scene.add(this.ring);
  }

  status(line) {
    el('status').textContent = line;
  }

  // A `stats` message of the live feed.
  stats(s) {
    const stats = el('stats');
    stats.replaceChildren(
      text('div', `tick ${s.tick} at ${s.tick_hz} Hz, snapshots ${s.snapshot_hz} Hz`),
      text('div', `tick time p50 ${s.tick_ms_p50.toFixed(3)} ms, p99 ${s.tick_ms_p99.toFixed(3)} ms`),
      text('div', `${s.players.length} players, ${s.spectators} spectators`),
    );
    const table = document.createElement('table');
    for (const p of s.players.slice(0, 200)) {
      const row = document.createElement('tr');
      row.append(text('td', `#${p.client}`), text('td', p.name), text('td', `${p.kbps.toFixed(1)} kbit/s`));
      if (p.client === this.followed) row.classList.add('followed');
      row.addEventListener('click', () => this.follow(p.client === this.followed ? null : p.client));
      table.append(row);
    }
    el('players').replaceChildren(table);
    el('corrections').replaceChildren(
      ...s.corrections.map((c) => text('div',
        `tick ${c.tick}: ${c.from_hz} → ${c.to_hz} Hz, dt ${c.dt.toFixed(5)} s (velocities kept by the dt-change correction)`)),
    );
    this.showFollowed(s.followed);
    this.view.setPlayers(s.players);
  }

  follow(client) {
    this.followed = client;
    this.onFollow(client);
  }

  showFollowed(f) {
    const box = el('follow');
    if (!f) {
      box.replaceChildren();
      this.ring.visible = false;
      return;
    }
    const lines = [text('div', `following #${f.client} ${f.name}`)];
    lines.push(text('div', f.interest_radius > 0 ? `interest radius ${f.interest_radius} m` : 'no interest radius: sent everything'));
    if (f.last_sent) {
      const l = f.last_sent;
      lines.push(text('div', `last sent: tick ${l.tick}, ${l.bodies} bodies, ${l.particles} particles`));
    }
    box.replaceChildren(...lines);
    const pos = this.view.state.positions;
    const p = f.avatar;
    this.ring.visible = f.interest_radius > 0 && this.view.state.present[p] === 1;
    if (this.ring.visible) {
      this.ring.position.set(pos[3 * p], pos[3 * p + 1] - (this.view.description.avatars?.radius ?? 0), pos[3 * p + 2]);
      this.ring.scale.setScalar(f.interest_radius);
    }
    this.view.requestRender();
  }
}
