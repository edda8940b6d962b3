//! A real browser for the viewer's tests: Debian's headless Chromium driven
//! over WebDriver (`chromedriver`, through `fantoccini`), with the flags of
//! [`quiver_view::browser::CHROMIUM_FLAGS`] and a fresh profile. It loads a
//! page, evaluates JavaScript, waits (bounded) for conditions, takes
//! screenshots and reads the console's errors (chromedriver's browser log).
//!
//! chromedriver runs in a process group of its own, ended with the browser
//! it started when [`Browser`] is dropped.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use fantoccini::wd::WebDriverCompatibleCommand;
use fantoccini::{Client, ClientBuilder};
use quiver_view::browser::{CHROMIUM_FLAGS, Profile, find_chromium};
use serde_json::{Value, json};

/// How long chromedriver and a new session get to come up.
const START: Duration = Duration::from_secs(60);

/// A pixel image (RGBA, row-major), as a screenshot decodes.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

/// A rectangle of pixels, `x0..x1` by `y0..y1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Rect {
    pub fn contains(&self, x: u32, y: u32) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }
}

impl Image {
    pub fn decode_png(bytes: &[u8]) -> anyhow::Result<Image> {
        let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
        let mut reader = decoder.read_info().context("not a PNG")?;
        let mut buffer = vec![0; reader.output_buffer_size().context("PNG too large")?];
        let info = reader
            .next_frame(&mut buffer)
            .context("cannot decode the PNG")?;
        let channels = info.color_type.samples();
        let mut rgba = Vec::with_capacity((info.width * info.height * 4) as usize);
        for px in buffer[..info.buffer_size()].chunks(channels) {
            match channels {
                4 => rgba.extend_from_slice(px),
                3 => rgba.extend_from_slice(&[px[0], px[1], px[2], 255]),
                2 => rgba.extend_from_slice(&[px[0], px[0], px[0], px[1]]),
                _ => rgba.extend_from_slice(&[px[0], px[0], px[0], 255]),
            }
        }
        Ok(Image {
            width: info.width,
            height: info.height,
            rgba,
        })
    }

    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = ((y * self.width + x) * 4) as usize;
        [
            self.rgba[i],
            self.rgba[i + 1],
            self.rgba[i + 2],
            self.rgba[i + 3],
        ]
    }

    /// Pixels that differ from `other`'s, counted inside `inside` and
    /// outside every rectangle of `outside_all`.
    pub fn differences(&self, other: &Image, inside: &[Rect], excluded: &[Rect]) -> (usize, usize) {
        let mut within = 0;
        let mut elsewhere = 0;
        for y in 0..self.height.min(other.height) {
            for x in 0..self.width.min(other.width) {
                if self.pixel(x, y) == other.pixel(x, y) {
                    continue;
                }
                if inside.iter().any(|r| r.contains(x, y)) {
                    within += 1;
                }
                if !excluded.iter().any(|r| r.contains(x, y)) {
                    elsewhere += 1;
                }
            }
        }
        (within, elsewhere)
    }

    /// How many distinct colours the image has (capped at `cap`): a blank
    /// or one-colour picture has one.
    pub fn colours(&self, cap: usize) -> usize {
        let mut seen = std::collections::HashSet::new();
        for px in self.rgba.chunks(4) {
            seen.insert([px[0], px[1], px[2]]);
            if seen.len() >= cap {
                break;
            }
        }
        seen.len()
    }
}

/// chromedriver's browser log (a Selenium extension it keeps).
#[derive(Debug)]
struct BrowserLog;

impl WebDriverCompatibleCommand for BrowserLog {
    fn endpoint(
        &self,
        base: &url::Url,
        session: Option<&str>,
    ) -> Result<url::Url, url::ParseError> {
        base.join(&format!("session/{}/se/log", session.unwrap_or_default()))
    }

    fn method_and_body(&self, _: &url::Url) -> (http::Method, Option<String>) {
        (
            http::Method::POST,
            Some(json!({ "type": "browser" }).to_string()),
        )
    }
}

/// A headless Chromium session.
#[derive(Debug)]
pub struct Browser {
    client: Option<Client>,
    driver: Child,
    _profile: Profile,
}

fn free_port() -> anyhow::Result<u16> {
    let listener = std::net::TcpListener::bind(("127.0.0.1", 0))?;
    Ok(listener.local_addr()?.port())
}

impl Browser {
    /// Starts chromedriver and a browser whose window is `width` × `height`.
    pub async fn start(width: u32, height: u32) -> anyhow::Result<Browser> {
        let chromium = find_chromium()?;
        let chromedriver =
            std::env::var_os("QUIVER_CHROMEDRIVER").unwrap_or_else(|| "chromedriver".into());
        let port = free_port()?;
        let mut command = Command::new(&chromedriver);
        command
            .arg(format!("--port={port}"))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        std::os::unix::process::CommandExt::process_group(&mut command, 0);
        let driver = command.spawn().with_context(|| {
            format!("cannot run {chromedriver:?} (apt-get install chromium-driver)")
        })?;
        let profile = Profile::new()?;
        let mut browser = Browser {
            client: None,
            driver,
            _profile: profile,
        };
        let end = Instant::now() + START;
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            if Instant::now() > end {
                bail!("chromedriver did not listen on port {port} within {START:?}");
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        let mut args: Vec<String> = CHROMIUM_FLAGS.iter().map(|f| f.to_string()).collect();
        args.push(format!(
            "--user-data-dir={}",
            browser._profile.path().display()
        ));
        args.push(format!("--window-size={width},{height}"));
        let capabilities = json!({
            "browserName": "chrome",
            "goog:chromeOptions": { "binary": chromium, "args": args },
            "goog:loggingPrefs": { "browser": "ALL" },
        });
        let Value::Object(capabilities) = capabilities else {
            bail!("capabilities are an object");
        };
        let connector = hyper_util::client::legacy::connect::HttpConnector::new();
        let mut builder = ClientBuilder::new(connector);
        builder.capabilities(capabilities);
        let url = format!("http://127.0.0.1:{port}");
        let client = tokio::time::timeout(START, builder.connect(&url))
            .await
            .context("no WebDriver session within the time")?
            .context("cannot start a WebDriver session")?;
        browser.client = Some(client);
        Ok(browser)
    }

    fn client(&self) -> &Client {
        // Set in `start` before the browser is handed out.
        self.client.as_ref().expect("a session")
    }

    pub async fn goto(&self, url: &str) -> anyhow::Result<()> {
        self.client()
            .goto(url)
            .await
            .with_context(|| format!("cannot load {url}"))
    }

    /// The value of the JavaScript expression `expression`.
    pub async fn eval(&self, expression: &str) -> anyhow::Result<Value> {
        let script = format!("return ({expression});");
        self.client()
            .execute(&script, Vec::new())
            .await
            .with_context(|| format!("cannot evaluate `{expression}`"))
    }

    /// Waits until `expression` is true, polling; false after `timeout`.
    pub async fn wait_for(&self, expression: &str, timeout: Duration) -> anyhow::Result<bool> {
        let end = Instant::now() + timeout;
        loop {
            match self.eval(expression).await {
                Ok(value) if value.as_bool() == Some(true) => return Ok(true),
                Ok(_) => {}
                // A page busy rendering in software GL on a loaded machine
                // can hold its main thread past WebDriver's script timeout:
                // that is "not yet", asked again until `timeout`.
                Err(e) if is_script_timeout(&e) && Instant::now() < end => {}
                Err(e) => return Err(e),
            }
            if Instant::now() > end {
                return Ok(false);
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    pub async fn screenshot(&self) -> anyhow::Result<Image> {
        let png = self
            .client()
            .screenshot()
            .await
            .context("cannot take a screenshot")?;
        Image::decode_png(&png)
    }

    /// The console's errors (level SEVERE) since the last call.
    pub async fn console_errors(&self) -> anyhow::Result<Vec<String>> {
        let log = self
            .client()
            .issue_cmd(BrowserLog)
            .await
            .context("cannot read the browser log")?;
        Ok(log
            .as_array()
            .map(|entries| {
                entries
                    .iter()
                    .filter(|e| e["level"] == "SEVERE")
                    .map(|e| e["message"].as_str().unwrap_or_default().to_string())
                    .collect()
            })
            .unwrap_or_default())
    }

    /// Ends the session (the browser exits) and chromedriver.
    pub async fn close(mut self) -> anyhow::Result<()> {
        if let Some(client) = self.client.take() {
            let _ = tokio::time::timeout(Duration::from_secs(20), client.close()).await;
        }
        Ok(())
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        // The whole group: chromedriver and the browser it started.
        let group = format!("-{}", self.driver.id());
        let _ = Command::new("kill").args(["-KILL", "--", &group]).status();
        let _ = self.driver.wait();
    }
}

fn is_script_timeout(error: &anyhow::Error) -> bool {
    error.chain().any(|cause| {
        matches!(
            cause.downcast_ref::<fantoccini::error::CmdError>(),
            Some(fantoccini::error::CmdError::Standard(e))
                if e.error == fantoccini::error::ErrorStatus::ScriptTimeout
        )
    })
}
