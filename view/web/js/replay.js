// Replay of an offline run (a .qrec recording or simulate's CSV): every
// frame is in memory; play/pause, speed and a time slider pick the frame
// shown, the last one at or before the replay's clock.

const el = (id) => document.getElementById(id);

export class Replay {
  constructor(view, frames, options) {
    this.view = view;
    this.frames = frames;
    this.start = frames.length ? frames[0].time : 0;
    this.end = frames.length ? frames[frames.length - 1].time : 0;
    this.time = options.at ?? this.start;
    this.speed = 1;
    this.playing = options.at === undefined;
    this.shown = -1;
    el('replay').hidden = options.overlays === false;
    const slider = el('slider');
    slider.min = String(this.start);
    slider.max = String(this.end);
    slider.addEventListener('input', () => this.seek(Number(slider.value)));
    el('play').addEventListener('click', () => this.setPlaying(!this.playing));
    el('speed').addEventListener('change', (e) => { this.speed = Number(e.target.value); });
    this.setPlaying(this.playing);
    this.seek(this.time);
    let last = performance.now();
    const tick = (now) => {
      const elapsed = (now - last) / 1000;
      last = now;
      if (this.playing) {
        let t = this.time + elapsed * this.speed;
        if (t > this.end) t = this.start;
        this.seek(t);
      }
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  }

  setPlaying(playing) {
    this.playing = playing;
    el('play').textContent = playing ? 'pause' : 'play';
  }

  // The index of the last frame at or before `t`.
  indexAt(t) {
    let lo = 0;
    let hi = this.frames.length - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (this.frames[mid].time <= t + 1e-9) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  seek(t) {
    this.time = Math.min(Math.max(t, this.start), this.end);
    el('slider').value = String(this.time);
    el('clock').textContent = `${this.time.toFixed(2)} s`;
    if (this.frames.length === 0) return;
    const index = this.indexAt(this.time);
    if (index !== this.shown) {
      this.shown = index;
      this.view.show(this.frames[index]);
    }
  }
}
