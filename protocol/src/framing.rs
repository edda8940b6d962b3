//! Length-prefixed frames on a reliable stream: a 4-byte little-endian length,
//! then that many bytes. [`FrameDecoder`] takes bytes as they arrive and hands
//! back whole frames; a length over the limit is an error before any allocation.

use crate::codec::ProtocolError;

/// Prefixes `payload` with its length.
pub fn frame(payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(4 + payload.len());
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// Reassembles frames from a byte stream.
#[derive(Debug)]
pub struct FrameDecoder {
    buffer: Vec<u8>,
    limit: usize,
}

impl FrameDecoder {
    pub fn new(limit: usize) -> Self {
        Self {
            buffer: Vec::new(),
            limit,
        }
    }

    /// Adds received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buffer.extend_from_slice(bytes);
    }

    /// Bytes received but not yet part of a whole frame.
    pub fn pending(&self) -> usize {
        self.buffer.len()
    }

    /// The next whole frame, `Ok(None)` when more bytes are needed, or an error
    /// when the announced length is over the limit (the stream is then unusable).
    pub fn next_frame(&mut self) -> Result<Option<Vec<u8>>, ProtocolError> {
        if self.buffer.len() < 4 {
            return Ok(None);
        }
        let length = u32::from_le_bytes([
            self.buffer[0],
            self.buffer[1],
            self.buffer[2],
            self.buffer[3],
        ]) as usize;
        if length > self.limit {
            return Err(ProtocolError::TooLarge {
                size: length,
                limit: self.limit,
            });
        }
        if self.buffer.len() < 4 + length {
            return Ok(None);
        }
        let frame = self.buffer[4..4 + length].to_vec();
        self.buffer.drain(..4 + length);
        Ok(Some(frame))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_survive_any_split() {
        let messages: Vec<Vec<u8>> = vec![b"hello".to_vec(), vec![], vec![7; 1000]];
        let stream: Vec<u8> = messages.iter().flat_map(|m| frame(m)).collect();
        for chunk in [1, 3, 7, 1000, stream.len()] {
            let mut decoder = FrameDecoder::new(4096);
            let mut out = Vec::new();
            for piece in stream.chunks(chunk) {
                decoder.push(piece);
                while let Some(f) = decoder.next_frame().expect("within limit") {
                    out.push(f);
                }
            }
            assert_eq!(out, messages, "chunk size {chunk}");
            assert_eq!(decoder.pending(), 0);
        }
    }

    #[test]
    fn a_hostile_length_is_refused_before_allocating() {
        let mut decoder = FrameDecoder::new(1024);
        decoder.push(&u32::MAX.to_le_bytes());
        assert!(matches!(
            decoder.next_frame(),
            Err(ProtocolError::TooLarge { .. })
        ));
    }
}
