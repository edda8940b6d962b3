//! What an operator meets, against the real `quiver-server` over real QUIC
//! on loopback: one log line per join, refusal, kick, leave and tick-rate
//! change with the client id and name (text and JSON); `players` on
//! standard input; `quiver-client admin`'s requests (players, status,
//! tick-rate, kick) with the admin token; the client's errors for a wrong
//! fingerprint and a port where nothing listens. Every wait is bounded.

use std::time::Duration;

use anyhow::Context;
use quiver_client::net::admin::{self, AdminError};
use quiver_client::net::{CertPin, ConnectOptions, Connection, NetError};
use quiver_protocol::control::AdminCommand;
use quiver_tests::scratch_dir;

mod support;

use support::{ServerProcess, WAIT, closed_reason, line_containing, line_starting, welcomed_id};

const ADMIN_TOKEN: &str = "an admin token of the operators test";

/// A server with an admin token and connect tokens, its log as `format`.
fn server(
    tag: &str,
    format: &str,
) -> anyhow::Result<(ServerProcess, String, quiver_tests::ScratchDir)> {
    let data = scratch_dir(tag);
    let secret = support::write_secret(&data)?;
    let admin = data.join("admin-token");
    std::fs::write(&admin, ADMIN_TOKEN)?;
    let admin = admin.to_str().context("UTF-8 path")?.to_string();
    let server = ServerProcess::start(
        &data,
        &[
            "--auth-secret-file",
            &secret,
            "--admin-token-file",
            &admin,
            "--log-format",
            format,
        ],
    )?;
    Ok((server, secret, data))
}

fn admin_options(server: &ServerProcess) -> anyhow::Result<ConnectOptions> {
    let mut options = ConnectOptions::new(server.addr, server.pin()?, "op");
    options.token = Some(ADMIN_TOKEN.into());
    Ok(options)
}

async fn ask(server: &ServerProcess, command: AdminCommand) -> Result<String, AdminError> {
    let options = admin_options(server).map_err(|e| AdminError::Closed(e.to_string()))?;
    admin::request(options, command, Duration::from_secs(10)).await
}

#[test]
fn every_join_refusal_kick_leave_and_rate_change_is_one_log_line() -> anyhow::Result<()> {
    let (mut server, secret, _data) = server("ops-logs", "text")?;
    let runtime = tokio::runtime::Runtime::new()?;
    runtime.block_on(async {
        let token = support::issue_token(&secret, 42, "ada", 300)?;
        let mut ada = server.connect("ada", Some(token)).await?;
        let ada_id = welcomed_id(&mut ada).await?;
        let joined = line_containing(&server.stderr, "joined", WAIT)?;
        assert!(
            joined.contains(&format!("client={ada_id}")) && joined.contains("name=\"ada\""),
            "{joined}"
        );

        let mut forged = server.connect("eve", Some("00ff".into())).await?;
        let reason = closed_reason(&mut forged, WAIT).await?;
        let refused = line_containing(&server.stderr, "refused", WAIT)?;
        assert!(refused.contains("name=\"eve\""), "{refused}");
        assert!(reason.contains("token"), "{reason}");
        assert!(refused.contains("reason="), "{refused}");

        server.command("tick-rate 25")?;
        let changed = line_containing(&server.stderr, "cause=\"operator\"", WAIT)?;
        assert!(
            changed.contains("tick rate changed") && changed.contains("to_hz=25"),
            "{changed}"
        );

        server.command("players")?;
        let heading = line_starting(&server.stdout, "players:", WAIT)?;
        assert!(heading.starts_with("1 of 1024"), "{heading}");
        let row = line_containing(&server.stdout, "ada", WAIT)?;
        assert_eq!(row.trim(), format!("{ada_id} ada playing"));

        server.command(&format!("kick {ada_id} enough"))?;
        let kicked = line_containing(&server.stderr, "kicked", WAIT)?;
        assert!(
            kicked.contains(&format!("client={ada_id}"))
                && kicked.contains("name=\"ada\"")
                && kicked.contains("enough"),
            "{kicked}"
        );
        assert!(closed_reason(&mut ada, WAIT).await?.contains("enough"));

        let token = support::issue_token(&secret, 43, "bob", 300)?;
        let mut bob = server.connect("bob", Some(token)).await?;
        let bob_id = welcomed_id(&mut bob).await?;
        bob.leave().await;
        let left = line_containing(&server.stderr, " left", WAIT)?;
        assert!(
            left.contains(&format!("client={bob_id}")) && left.contains("name=\"bob\""),
            "{left}"
        );
        anyhow::Ok(())
    })
}

#[test]
fn json_logs_give_the_fields_apart() -> anyhow::Result<()> {
    let (server, secret, _data) = server("ops-json", "json")?;
    let runtime = tokio::runtime::Runtime::new()?;
    runtime.block_on(async {
        let token = support::issue_token(&secret, 7, "ada", 300)?;
        let mut ada = server.connect("ada", Some(token)).await?;
        let id = welcomed_id(&mut ada).await?;
        let line = line_containing(&server.stderr, "\"joined\"", WAIT)?;
        let json: serde_json::Value = serde_json::from_str(&line).context("a JSON line")?;
        assert_eq!(json["fields"]["client"], id);
        assert_eq!(json["fields"]["name"], "ada");
        assert_eq!(json["level"], "INFO");
        anyhow::Ok(())
    })
}

#[test]
fn admin_requests_answer_with_the_admin_token_only() -> anyhow::Result<()> {
    let (server, secret, _data) = server("ops-admin", "text")?;
    let runtime = tokio::runtime::Runtime::new()?;
    runtime.block_on(async {
        let token = support::issue_token(&secret, 1, "ada", 300)?;
        let mut ada = server.connect("ada", Some(token)).await?;
        let ada_id = welcomed_id(&mut ada).await?;

        let players = ask(&server, AdminCommand::Players).await?;
        assert!(players.starts_with("players: 2 of 1024"), "{players}");
        assert!(
            players.contains(&format!("{ada_id} ada playing")),
            "{players}"
        );
        assert!(players.contains("op playing admin"), "{players}");

        let status = ask(&server, AdminCommand::Status).await?;
        assert!(status.starts_with("status: tick "), "{status}");
        assert!(status.contains(" joins="), "{status}");

        let rate = ask(&server, AdminCommand::SetTickRate { hz: 20 }).await?;
        assert_eq!(rate, "ok: tick rate 20 Hz");
        let refused = ask(&server, AdminCommand::SetTickRate { hz: 0 }).await;
        assert!(
            matches!(refused, Err(AdminError::Refused(_))),
            "{refused:?}"
        );

        let missing = ask(
            &server,
            AdminCommand::Kick {
                client: 999,
                reason: "who".into(),
            },
        )
        .await;
        let missing = missing.expect_err("no client 999");
        assert_eq!(
            missing.to_string(),
            "the server refused: kick: no client 999"
        );
        let kick = AdminCommand::Kick {
            client: ada_id,
            reason: "by the admin".into(),
        };
        assert_eq!(ask(&server, kick).await?, format!("ok: kicked {ada_id}"));
        assert!(
            closed_reason(&mut ada, WAIT)
                .await?
                .contains("by the admin")
        );

        // A wrong admin token is a player without a connect token: refused.
        let mut options = admin_options(&server)?;
        options.token = Some("not the admin token at all".into());
        let wrong = admin::request(options, AdminCommand::Players, Duration::from_secs(10)).await;
        assert!(matches!(wrong, Err(AdminError::Closed(_))), "{wrong:?}");
        anyhow::Ok(())
    })
}

#[test]
fn a_wrong_fingerprint_and_a_closed_port_say_so_at_once() -> anyhow::Result<()> {
    let data = scratch_dir("ops-errors");
    let server = ServerProcess::start(&data, &[])?;
    let runtime = tokio::runtime::Runtime::new()?;
    runtime.block_on(async {
        let wrong = CertPin::from_hex(&"ab".repeat(32))?;
        let options = ConnectOptions::new(server.addr, wrong, "ada");
        let error = Connection::connect(options).await.expect_err("wrong pin");
        assert!(
            matches!(error, NetError::FingerprintMismatch { .. }),
            "{error}"
        );
        let expected = format!(
            "fingerprint mismatch: the server presents {}",
            server.fingerprint
        );
        assert!(error.to_string().contains(&expected), "{error}");

        // A port where nothing listens: said by the closed-port probe, not
        // by the handshake's timeout (made too long to be what answers).
        let closed = std::net::UdpSocket::bind("127.0.0.1:0")?.local_addr()?;
        let mut options = ConnectOptions::new(closed, server.pin()?, "ada");
        options.handshake_timeout = Duration::from_secs(120);
        let error = Connection::connect(options)
            .await
            .expect_err("nothing there");
        assert!(matches!(error, NetError::NotListening { .. }), "{error}");
        anyhow::Ok(())
    })
}

#[test]
fn the_scenes_max_players_holds() -> anyhow::Result<()> {
    let data = scratch_dir("ops-max-players");
    let scene = data.join("small.toml");
    std::fs::write(
        &scene,
        "[[particle]]\nposition = [0.0, 0.0, 0.0]\nmass = 0\n\n\
         [[constraint]]\nkind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\n\n\
         [avatar]\nshape = \"sphere\"\nradius = 0.4\nmass = 80.0\nmax_players = 2\n\
         spawn = [[0.0, 1.0, 0.0]]\n",
    )?;
    let scene = scene.to_str().context("UTF-8 path")?;
    let server = ServerProcess::start(&data, &["--scene", scene, "--max-clients", "16"])?;
    let runtime = tokio::runtime::Runtime::new()?;
    runtime.block_on(async {
        let mut first = server.connect("one", None).await?;
        welcomed_id(&mut first).await?;
        let mut second = server.connect("two", None).await?;
        welcomed_id(&mut second).await?;
        let mut third = server.connect("three", None).await?;
        let reason = closed_reason(&mut third, WAIT).await?;
        assert!(reason.contains("server full: 2/2 players"), "{reason}");
        anyhow::Ok(())
    })
}

#[test]
fn a_flag_wins_over_its_variable_which_wins_over_the_config_file() -> anyhow::Result<()> {
    let data = scratch_dir("ops-precedence");
    let config = data.join("quiver.toml");
    std::fs::write(&config, "tick-hz = 20\nsnapshot-hz = 10\nmax-clients = 7\n")?;
    let config = config.to_str().context("UTF-8 path")?;
    let server = ServerProcess::start_with_env(
        &data,
        &["--config", config, "--max-clients", "11"],
        &[("QUIVER_TICK_HZ", "40"), ("QUIVER_MAX_CLIENTS", "9")],
    )?;
    let serving = line_containing(&server.stderr, "serving on", WAIT)?;
    // The flag over the variable, the variable over the file, the file
    // over the default.
    for field in ["max_clients=11", "tick_hz=40", "snapshot_hz=10"] {
        assert!(serving.contains(field), "{field}: {serving}");
    }
    Ok(())
}
