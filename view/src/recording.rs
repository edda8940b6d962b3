//! Offline runs for replay: a compact recording of its own (`.qrec`, written
//! by `quiver-server simulate --record`) and `simulate --out`'s CSV, both read
//! into one [`Recording`]: the scene it ran and, per recorded step, every
//! movable particle's quantised position.
//!
//! A `.qrec` file is the magic `QREC`, then length-prefixed bincode frames
//! ([`quiver_protocol::framing`]): a [`Header`] (the format version, the
//! scene's name and TOML source, so the file alone replays), then one
//! [`StoredFrame`] per recorded step, its particles bit-packed by the
//! snapshot codec as a delta against the step before. Particles at rest cost
//! a few bits a step, which is what makes it compact: a CSV row is ~40 bytes
//! per particle per step.

use std::io::{BufRead, Write};

use quiver_physics::World;
use quiver_protocol::ProtocolError;
use quiver_protocol::codec;
use quiver_protocol::datagram::{ParticleState, SnapshotBody};
use quiver_protocol::framing::{self, FrameDecoder};
use quiver_protocol::snapshot::{codec as snapshot_codec, quantize};
use serde::{Deserialize, Serialize};

/// The first bytes of every `.qrec` file.
pub const MAGIC: [u8; 4] = *b"QREC";
/// Bumped on every incompatible change of the file.
pub const FORMAT: u32 = 1;
/// The CSV header `simulate --out` writes, exactly.
pub const CSV_HEADER: &str = "step,time,particle,x,y,z";
/// Largest stored frame accepted (bytes).
const MAX_STORED_FRAME: usize = quiver_protocol::MAX_CONTROL_FRAME;
/// Parts of a stored frame are this large at most: one part holds the
/// codec's limit of 65,535 entities well within it.
const PART_BYTES: usize = 1 << 22;

/// An offline run, ready to replay.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recording {
    pub scene_name: String,
    /// The scene's TOML, when the file carries it (`.qrec`); a CSV does not.
    pub scene_source: Option<String>,
    pub frames: Vec<Recorded>,
}

/// One recorded step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recorded {
    pub step: u64,
    pub time: f64,
    pub state: SnapshotBody,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct Header {
    pub format: u32,
    pub scene_name: String,
    pub scene_source: String,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct StoredFrame {
    pub step: u64,
    pub time: f64,
    /// Snapshot codec parts, against the previous frame's state (the first
    /// frame: in full).
    pub parts: Vec<Vec<u8>>,
}

#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
    #[error("not a recording: it does not start with QREC")]
    Magic,
    #[error("recording format {0} is not supported (this build reads format {FORMAT})")]
    Format(u32),
    #[error("the recording is cut short: {0}")]
    Truncated(&'static str),
    #[error("recording frame {index}: {source}")]
    Frame {
        index: usize,
        #[source]
        source: ProtocolError,
    },
    #[error("the recording's header: {0}")]
    Header(#[source] ProtocolError),
    #[error("line {line}: {reason}")]
    Csv { line: usize, reason: String },
    #[error("particle {index} is not in the scene, which has {count} particles")]
    Particle { index: u32, count: usize },
}

/// Every movable particle's quantised position (velocities left at zero:
/// a replay draws, it does not extrapolate).
pub fn particles_of(world: &World) -> SnapshotBody {
    let particles = world.particles();
    let positions = particles.positions();
    SnapshotBody {
        bodies: Vec::new(),
        particles: particles
            .inverse_masses()
            .iter()
            .enumerate()
            .filter(|(_, w)| **w > 0.0)
            .map(|(i, _)| ParticleState {
                index: i as u32,
                position: quantize::position(positions[i]),
                velocity: [0; 3],
            })
            .collect(),
    }
}

/// Writes a `.qrec` file, a frame at a time.
#[derive(Debug)]
pub struct RecordingWriter<W: Write> {
    out: W,
    previous: Option<SnapshotBody>,
}

impl<W: Write> RecordingWriter<W> {
    /// Writes the magic and the header.
    pub fn new(mut out: W, scene_name: &str, scene_source: &str) -> Result<Self, RecordingError> {
        let header = Header {
            format: FORMAT,
            scene_name: scene_name.to_string(),
            scene_source: scene_source.to_string(),
        };
        let bytes = codec::encode(&header, "recording header").map_err(RecordingError::Header)?;
        out.write_all(&MAGIC)
            .and_then(|()| out.write_all(&framing::frame(&bytes)))
            .map_err(|source| RecordingError::Io {
                what: "cannot write the recording".into(),
                source,
            })?;
        Ok(Self {
            out,
            previous: None,
        })
    }

    /// Records `world` as it is after `step` steps.
    pub fn push(&mut self, step: u64, world: &World) -> Result<(), RecordingError> {
        let state = particles_of(world);
        let index = step as usize;
        let frame_error = |source| RecordingError::Frame { index, source };
        let parts = snapshot_codec::encode(&state, self.previous.as_ref(), PART_BYTES)
            .map_err(frame_error)?;
        let stored = StoredFrame {
            step,
            time: world.time(),
            parts,
        };
        let bytes = codec::encode(&stored, "recording frame").map_err(frame_error)?;
        self.out
            .write_all(&framing::frame(&bytes))
            .map_err(|source| RecordingError::Io {
                what: "cannot write the recording".into(),
                source,
            })?;
        self.previous = Some(state);
        Ok(())
    }

    /// The writer back (to flush or close it).
    pub fn into_inner(self) -> W {
        self.out
    }
}

/// Reads a whole `.qrec` file's bytes.
pub fn read_qrec(bytes: &[u8]) -> Result<Recording, RecordingError> {
    let body = bytes.strip_prefix(&MAGIC).ok_or(RecordingError::Magic)?;
    let mut frames = FrameDecoder::new(MAX_STORED_FRAME);
    frames.push(body);
    let header_bytes = frames
        .next_frame()
        .map_err(RecordingError::Header)?
        .ok_or(RecordingError::Truncated("no header"))?;
    let header: Header = codec::decode(&header_bytes, MAX_STORED_FRAME, "recording header")
        .map_err(RecordingError::Header)?;
    if header.format != FORMAT {
        return Err(RecordingError::Format(header.format));
    }
    let mut recording = Recording {
        scene_name: header.scene_name,
        scene_source: Some(header.scene_source),
        frames: Vec::new(),
    };
    let mut previous: Option<SnapshotBody> = None;
    loop {
        let index = recording.frames.len();
        let frame_error = |source| RecordingError::Frame { index, source };
        let Some(bytes) = frames.next_frame().map_err(frame_error)? else {
            break;
        };
        let stored: StoredFrame =
            codec::decode(&bytes, MAX_STORED_FRAME, "recording frame").map_err(frame_error)?;
        let mut state = SnapshotBody::default();
        for part in &stored.parts {
            snapshot_codec::decode_part(part, previous.as_ref(), &mut state)
                .map_err(frame_error)?;
        }
        previous = Some(state.clone());
        recording.frames.push(Recorded {
            step: stored.step,
            time: stored.time,
            state,
        });
    }
    if frames.pending() > 0 {
        return Err(RecordingError::Truncated("the last frame is incomplete"));
    }
    Ok(recording)
}

/// Reads `simulate --out`'s CSV (`step,time,particle,x,y,z`, rows grouped
/// by step) for a scene of `particle_count` particles.
pub fn read_csv(
    reader: impl BufRead,
    scene_name: &str,
    particle_count: usize,
) -> Result<Recording, RecordingError> {
    let mut recording = Recording {
        scene_name: scene_name.to_string(),
        scene_source: None,
        frames: Vec::new(),
    };
    let mut lines = reader.lines().enumerate();
    let header = match lines.next() {
        Some((_, line)) => line.map_err(|source| RecordingError::Io {
            what: "cannot read the CSV".into(),
            source,
        })?,
        None => return Err(RecordingError::Truncated("the CSV is empty")),
    };
    if header.trim_end() != CSV_HEADER {
        return Err(RecordingError::Csv {
            line: 1,
            reason: format!("the header is `{header}`, expected `{CSV_HEADER}`"),
        });
    }
    for (i, line) in lines {
        let line_no = i + 1;
        let line = line.map_err(|source| RecordingError::Io {
            what: format!("cannot read line {line_no} of the CSV"),
            source,
        })?;
        if line.trim().is_empty() {
            continue;
        }
        let row = parse_row(&line).map_err(|reason| RecordingError::Csv {
            line: line_no,
            reason,
        })?;
        if row.particle as usize >= particle_count {
            return Err(RecordingError::Particle {
                index: row.particle,
                count: particle_count,
            });
        }
        let new_step = recording.frames.last().is_none_or(|f| f.step != row.step);
        if new_step {
            if recording.frames.last().is_some_and(|f| f.step > row.step) {
                return Err(RecordingError::Csv {
                    line: line_no,
                    reason: format!("step {} comes after a later step", row.step),
                });
            }
            recording.frames.push(Recorded {
                step: row.step,
                time: row.time,
                state: SnapshotBody::default(),
            });
        }
        if let Some(frame) = recording.frames.last_mut() {
            frame.state.particles.push(ParticleState {
                index: row.particle,
                position: quantize::position(row.position.into()),
                velocity: [0; 3],
            });
        }
    }
    for frame in &mut recording.frames {
        frame.state.particles.sort_unstable_by_key(|p| p.index);
        frame.state.particles.dedup_by_key(|p| p.index);
    }
    Ok(recording)
}

struct Row {
    step: u64,
    time: f64,
    particle: u32,
    position: [f64; 3],
}

fn parse_row(line: &str) -> Result<Row, String> {
    let fields: Vec<&str> = line.trim_end().split(',').collect();
    if fields.len() != 6 {
        return Err(format!(
            "{} fields, expected 6 ({CSV_HEADER})",
            fields.len()
        ));
    }
    let number = |i: usize, name: &str| -> Result<f64, String> {
        let v: f64 = fields[i]
            .trim()
            .parse()
            .map_err(|_| format!("{name} `{}` is not a number", fields[i]))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(format!("{name} `{}` is not finite", fields[i]))
        }
    };
    let step = fields[0]
        .trim()
        .parse()
        .map_err(|_| format!("step `{}` is not a whole number", fields[0]))?;
    let particle = fields[2]
        .trim()
        .parse()
        .map_err(|_| format!("particle `{}` is not an index", fields[2]))?;
    Ok(Row {
        step,
        time: number(1, "time")?,
        particle,
        position: [number(3, "x")?, number(4, "y")?, number(5, "z")?],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pendulum() -> (quiver_scene::Scene, World) {
        let scene = quiver_scene::library::load_scene("pendulum").expect("built-in");
        let world = scene.build().expect("builds");
        (scene, world)
    }

    #[test]
    fn a_qrec_holds_every_step_it_was_given_and_its_scene() {
        let (_, mut world) = pendulum();
        let source = quiver_scene::library::builtin("pendulum").expect("built-in");
        let mut writer = RecordingWriter::new(Vec::new(), "pendulum", source).expect("header");
        let mut expected = Vec::new();
        for step in 0..50u64 {
            if step > 0 {
                world.step();
            }
            writer.push(step, &world).expect("frame");
            expected.push((step, world.time(), particles_of(&world)));
        }
        let bytes = writer.into_inner();
        let recording = read_qrec(&bytes).expect("reads");
        assert_eq!(recording.scene_name, "pendulum");
        assert_eq!(recording.scene_source.as_deref(), Some(source));
        assert_eq!(recording.frames.len(), 50);
        for (frame, (step, time, state)) in recording.frames.iter().zip(&expected) {
            assert_eq!((frame.step, frame.time.to_bits()), (*step, time.to_bits()));
            assert_eq!(&frame.state, state);
        }
        // The swinging bob moves every step, yet a step costs a few bytes.
        assert!(bytes.len() < 50 * 40, "{} bytes for 50 steps", bytes.len());
    }

    #[test]
    fn a_cut_or_foreign_file_is_refused_with_the_reason() {
        let (_, world) = pendulum();
        let mut writer = RecordingWriter::new(Vec::new(), "pendulum", "").expect("header");
        writer.push(0, &world).expect("frame");
        let bytes = writer.into_inner();
        assert!(matches!(
            read_qrec(&bytes[..bytes.len() - 2]),
            Err(RecordingError::Truncated(_))
        ));
        assert!(matches!(
            read_qrec(b"step,time,particle"),
            Err(RecordingError::Magic)
        ));
        let mut garbage = MAGIC.to_vec();
        garbage.extend_from_slice(&framing::frame(&[0xff; 9]));
        assert!(matches!(
            read_qrec(&garbage),
            Err(RecordingError::Header(_))
        ));
    }

    #[test]
    fn csv_rows_group_into_steps_and_bad_rows_name_their_line() {
        let csv = "step,time,particle,x,y,z\n0,0,0,0,2,0\n0,0,1,0.34,1.06,0\n1,0.016,0,0,2,0\n1,0.016,1,0.33,1.05,0\n";
        let recording = read_csv(csv.as_bytes(), "pendulum", 2).expect("reads");
        assert_eq!(recording.frames.len(), 2);
        assert_eq!(recording.frames[1].step, 1);
        assert_eq!(
            recording.frames[1].state.particles[1].position,
            quantize::position([0.33, 1.05, 0.0].into())
        );
        let bad = "step,time,particle,x,y,z\n0,0,0,0,2,0\n0,0,1,0.34,oops,0\n";
        let error = read_csv(bad.as_bytes(), "pendulum", 2).expect_err("refused");
        assert_eq!(error.to_string(), "line 3: y `oops` is not a number");
        let outside = "step,time,particle,x,y,z\n0,0,5,0,2,0\n";
        let error = read_csv(outside.as_bytes(), "pendulum", 2).expect_err("refused");
        assert_eq!(
            error.to_string(),
            "particle 5 is not in the scene, which has 2 particles"
        );
        let header = read_csv("a,b\n".as_bytes(), "pendulum", 2).expect_err("refused");
        assert!(
            header
                .to_string()
                .starts_with("line 1: the header is `a,b`")
        );
    }
}
