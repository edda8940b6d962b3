// The frame format of quiver-view's frame.rs: a 32-byte header (magic
// "QVF1", sequence u32, tick u64, time f64, body count u32, particle count
// u32), then 24-byte bodies (id u32, position i32 x3, orientation i16 x4)
// and 16-byte particles (index u32, position i32 x3), little-endian.

const HEADER = 32;
const BODY = 24;
const PARTICLE = 16;
const MAGIC = 0x31465651; // "QVF1" read as a little-endian u32

// Reads one frame from `buffer` (an ArrayBuffer) at `offset`, `length`
// bytes long. Throws an Error naming what is wrong.
export function decodeFrame(buffer, offset = 0, length = buffer.byteLength - offset) {
  if (length < HEADER) throw new Error(`a frame is at least ${HEADER} bytes, got ${length}`);
  const view = new DataView(buffer, offset, length);
  if (view.getUint32(0, true) !== MAGIC) throw new Error('not a frame: bad magic');
  const bodyCount = view.getUint32(24, true);
  const particleCount = view.getUint32(28, true);
  const expected = HEADER + bodyCount * BODY + particleCount * PARTICLE;
  if (expected !== length) {
    throw new Error(`a frame of ${bodyCount} bodies and ${particleCount} particles is ${expected} bytes, got ${length}`);
  }
  return {
    sequence: view.getUint32(4, true),
    tick: Number(view.getBigUint64(8, true)),
    time: view.getFloat64(16, true),
    bodyCount,
    particleCount,
    view,
  };
}

// Calls `body(id, x, y, z, qx, qy, qz, qw)` for each body of `frame`, in
// metres (`step` per unit) and a unit quaternion.
export function eachBody(frame, step, body) {
  const v = frame.view;
  for (let i = 0, at = HEADER; i < frame.bodyCount; i++, at += BODY) {
    body(
      v.getUint32(at, true),
      v.getInt32(at + 4, true) * step, v.getInt32(at + 8, true) * step, v.getInt32(at + 12, true) * step,
      v.getInt16(at + 16, true) / 32767, v.getInt16(at + 18, true) / 32767,
      v.getInt16(at + 20, true) / 32767, v.getInt16(at + 22, true) / 32767,
    );
  }
}

// Calls `particle(index, x, y, z)` for each particle of `frame`, in metres.
export function eachParticle(frame, step, particle) {
  const v = frame.view;
  const start = HEADER + frame.bodyCount * BODY;
  for (let i = 0, at = start; i < frame.particleCount; i++, at += PARTICLE) {
    particle(
      v.getUint32(at, true),
      v.getInt32(at + 4, true) * step, v.getInt32(at + 8, true) * step, v.getInt32(at + 12, true) * step,
    );
  }
}

// Splits a replay's frames.bin (frames, each after its u32 length) into frames.
export function splitFrames(buffer) {
  const frames = [];
  const view = new DataView(buffer);
  let at = 0;
  while (at + 4 <= buffer.byteLength) {
    const length = view.getUint32(at, true);
    at += 4;
    if (at + length > buffer.byteLength) throw new Error(`frame ${frames.length} is cut short`);
    frames.push(decodeFrame(buffer, at, length));
    at += length;
  }
  return frames;
}
