// The live spectator feed (`/live`): the scene description first (text),
// then binary frames and text `stats` / `feed` messages. The page asks for
// a frame rate (at most the server's snapshot rate) and whom to follow.

import { decodeFrame } from './frames.js';

export function connectLive(options, handlers) {
  const scheme = location.protocol === 'https:' ? 'wss:' : 'ws:';
  const socket = new WebSocket(`${scheme}//${location.host}/live`);
  socket.binaryType = 'arraybuffer';
  socket.addEventListener('open', () => handlers.status('connected, waiting for the scene'));
  socket.addEventListener('close', (e) => handlers.status(`feed closed${e.reason ? `: ${e.reason}` : ''}`));
  socket.addEventListener('message', (e) => {
    if (typeof e.data !== 'string') {
      handlers.frame(decodeFrame(e.data));
      return;
    }
    const message = JSON.parse(e.data);
    if (message.type === 'scene') {
      const rate = Math.min(options.rate ?? message.snapshot_hz, message.snapshot_hz);
      socket.send(JSON.stringify({ rate }));
      handlers.scene(message);
    } else if (message.type === 'stats') {
      handlers.stats(message);
    } else if (message.type === 'feed') {
      handlers.feed(message);
    }
  });
  return {
    follow(client) {
      if (socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify({ follow: client }));
    },
  };
}
