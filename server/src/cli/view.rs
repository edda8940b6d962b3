//! `quiver-server view`: an offline run in the viewer page. A `.qrec`
//! recording (`simulate --record`), simulate's CSV (with the scene it ran),
//! or a scene run here and now; served on `--http` until stopped, or taken
//! as one picture through headless Chromium (`--screenshot out.png --at 2s`).

use std::io::BufReader;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, bail};
use quiver_physics::World;
use quiver_scene::{Scene, library};
use quiver_view::browser::{self, Shot};
use quiver_view::recording::{self, Recorded};
use quiver_view::{Recording, Replay};

/// Where the page is served unless `--http` says otherwise.
pub const DEFAULT_VIEW_HTTP: &str = "127.0.0.1:8080";
/// How long a scene runs for its replay unless `--duration` or `--at` say.
const DEFAULT_DURATION: Duration = Duration::from_secs(10);

#[derive(Clone, Debug, clap::Args)]
pub struct ViewArgs {
    /// A recording (.qrec), simulate's CSV (.csv, with --scene), or a scene
    /// to run now (a built-in name or a scene file)
    pub file: String,
    /// The scene a CSV was simulated from (a built-in name or a scene file)
    #[arg(long, value_name = "NAME|FILE")]
    pub scene: Option<String>,
    /// Where to serve the page [default: 127.0.0.1:8080]
    #[arg(long, value_name = "ADDR")]
    pub http: Option<SocketAddr>,
    /// Write a picture of the page at --at to this PNG (headless Chromium) and exit
    #[arg(long, value_name = "PNG")]
    pub screenshot: Option<PathBuf>,
    /// The moment shown (`2s`, `500ms`): the picture's, or where the replay starts, paused
    #[arg(long, value_name = "DURATION", value_parser = quiver_flags::duration)]
    pub at: Option<Duration>,
    /// How long a scene runs for its replay (`10s`) [default: 10s, or --at]
    #[arg(long, value_name = "DURATION", value_parser = quiver_flags::duration)]
    pub duration: Option<Duration>,
    /// The picture's size in pixels [default: 960x540]
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
}

fn parse_size(text: &str) -> Result<(u32, u32), String> {
    let parse = |s: &str| {
        s.trim()
            .parse::<u32>()
            .ok()
            .filter(|v| (16..=4096).contains(v))
    };
    match text.split_once(['x', 'X']) {
        Some((w, h)) => match (parse(w), parse(h)) {
            (Some(w), Some(h)) => Ok((w, h)),
            _ => Err(format!(
                "`{text}`: width and height must be 16 to 4096 pixels"
            )),
        },
        None => Err(format!("`{text}` is not WIDTHxHEIGHT, e.g. 960x540")),
    }
}

/// The scene (built, before any step) and the run to replay.
pub fn load(args: &ViewArgs) -> anyhow::Result<(Recording, World)> {
    let path = Path::new(&args.file);
    let extension = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    match extension {
        "qrec" => {
            let bytes =
                std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
            let recording =
                recording::read_qrec(&bytes).with_context(|| format!("{}", path.display()))?;
            let source = recording.scene_source.clone().unwrap_or_default();
            let scene = Scene::from_str(&source, &recording.scene_name)
                .with_context(|| format!("{}: the recorded scene", path.display()))?;
            let world = scene.build().context("cannot build the recorded scene")?;
            check_particles(&recording, &world, path)?;
            Ok((recording, world))
        }
        "csv" => {
            let Some(name) = &args.scene else {
                bail!(
                    "{} holds positions only: give the scene it was simulated from with --scene NAME|FILE",
                    path.display()
                );
            };
            let world = build(name)?;
            let file = std::fs::File::open(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            let recording = recording::read_csv(BufReader::new(file), name, world.particle_count())
                .with_context(|| format!("{}", path.display()))?;
            Ok((recording, world))
        }
        _ => {
            let world = build(&args.file)?;
            let duration = args
                .duration
                .or(args.at.map(|at| at + Duration::from_millis(100)))
                .unwrap_or(DEFAULT_DURATION);
            let recording = run(&args.file, build(&args.file)?, duration);
            Ok((recording, world))
        }
    }
}

fn build(name: &str) -> anyhow::Result<World> {
    let scene = library::load_scene(name).context("cannot load the scene")?;
    scene.build().context("cannot build the scene")
}

fn check_particles(recording: &Recording, world: &World, path: &Path) -> anyhow::Result<()> {
    let count = world.particle_count();
    for frame in &recording.frames {
        if let Some(p) = frame
            .state
            .particles
            .iter()
            .find(|p| p.index as usize >= count)
        {
            bail!(
                "{}: step {} has particle {}, but the scene has {count}",
                path.display(),
                frame.step,
                p.index
            );
        }
    }
    Ok(())
}

/// Runs `world` for `duration` of simulated time, every step recorded.
fn run(name: &str, mut world: World, duration: Duration) -> Recording {
    let steps = (duration.as_secs_f64() / world.dt()).ceil() as u64;
    let mut recording = Recording {
        scene_name: name.to_string(),
        scene_source: None,
        frames: Vec::with_capacity(steps as usize + 1),
    };
    for step in 0..=steps {
        if step > 0 {
            world.step();
        }
        recording.frames.push(Recorded {
            step,
            time: world.time(),
            state: recording::particles_of(&world),
        });
    }
    recording
}

/// What `view` did, for its last words.
#[derive(Clone, Debug, PartialEq)]
pub enum Viewed {
    Served,
    Picture { path: PathBuf, at: f64 },
}

/// Serves `replay` on `addr` until `shutdown`, or takes the picture `args`
/// asks for. Must be called inside a tokio runtime.
pub async fn serve(
    args: &ViewArgs,
    replay: Replay,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> anyhow::Result<Viewed> {
    let router = replay.router();
    if let Some(out) = &args.screenshot {
        // A picture: any free loopback port, only for the browser.
        let listener = tokio::net::TcpListener::bind(("127.0.0.1", 0))
            .await
            .context("cannot listen on 127.0.0.1")?;
        let addr = listener.local_addr()?;
        let server = tokio::spawn(async move { axum::serve(listener, router).await });
        let at = args
            .at
            .map_or(replay.duration, |d| d.as_secs_f64())
            .min(replay.duration);
        let url = format!("http://{addr}/?at={at}&overlays=0");
        let (width, height) = args.size.unwrap_or((960, 540));
        let shot = Shot {
            width,
            height,
            ..Shot::default()
        };
        let path = out.clone();
        let taken =
            tokio::task::spawn_blocking(move || browser::screenshot(&url, &path, &shot)).await;
        server.abort();
        taken.context("the screenshot task failed")??;
        return Ok(Viewed::Picture {
            path: out.clone(),
            at,
        });
    }
    let addr = args.http.unwrap_or_else(|| {
        DEFAULT_VIEW_HTTP
            .parse()
            .unwrap_or(SocketAddr::from(([127, 0, 0, 1], 8080)))
    });
    let listener = tokio::net::TcpListener::bind(addr)
        .await
        .with_context(|| format!("cannot listen on {addr}"))?;
    let bound = listener.local_addr()?;
    println!(
        "viewer: http://{bound}/ (replay: {} frames, {:.2} s)",
        replay.frame_count, replay.duration
    );
    axum::serve(listener, router)
        .with_graceful_shutdown(shutdown)
        .await
        .context("the viewer's HTTP server failed")?;
    Ok(Viewed::Served)
}
