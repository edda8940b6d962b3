//! `--agones` against a stand-in SDK server (`quiver_tests::agones_sidecar`:
//! Agones's `sdk.proto` over real gRPC on loopback): the calls the real
//! `quiver-server` makes and their order, from start to `quit`; and an
//! unreachable SDK server as a clear error at start. This tests the
//! protocol, not a cluster.

use quiver_tests::agones_sidecar::{Call, Sidecar};
use quiver_tests::scratch_dir;

mod support;

use support::{ServerProcess, WAIT, welcomed_id};

/// What the server logged so far, for a failure's message.
fn logged(server: &ServerProcess) -> String {
    server.stderr.try_iter().collect::<Vec<_>>().join("\n")
}

/// Where `call` first is in `calls`.
fn first(calls: &[Call], call: &Call) -> Option<usize> {
    calls.iter().position(|c| c == call)
}

#[test]
fn the_server_is_ready_healthy_tracks_players_and_shuts_down_in_order() -> anyhow::Result<()> {
    let runtime = tokio::runtime::Runtime::new()?;
    let data = scratch_dir("agones");
    runtime.block_on(async {
        let sidecar = Sidecar::start().await?;
        let port = sidecar.addr.port().to_string();
        let mut server = ServerProcess::start_with_env(
            &data,
            &["--agones", "--scene", "playground", "--tick-hz", "50"],
            &[("AGONES_SDK_GRPC_PORT", port.as_str())],
        )?;
        let ready = sidecar
            .wait_for(WAIT, |c| c.contains(&Call::Ready))
            .await
            .map_err(anyhow::Error::msg)?;
        let label = |key: &str, value: &str| Call::SetLabel {
            key: key.into(),
            value: value.into(),
        };
        let scene = first(&ready, &label("quiver-scene", "playground"));
        let rate = first(&ready, &label("quiver-tick-hz", "50"));
        let ready_at = first(&ready, &Call::Ready);
        assert!(
            scene.is_some() && rate.is_some() && scene < ready_at && rate < ready_at,
            "labels before Ready: {ready:?}"
        );
        assert!(
            ready
                .iter()
                .any(|c| matches!(c, Call::SetPlayerCapacity(n) if *n > 0)),
            "{ready:?}"
        );

        // Health every second while the tick loop runs.
        sidecar
            .wait_for(WAIT, |c| {
                c.iter().filter(|c| **c == Call::Health).count() >= 2
            })
            .await
            .map_err(anyhow::Error::msg)?;

        // A player joins and leaves: tracked by its client id.
        let mut ada = server.connect("ada", None).await?;
        let id = welcomed_id(&mut ada).await?.to_string();
        sidecar
            .wait_for(WAIT, |c| c.contains(&Call::PlayerConnect(id.clone())))
            .await
            .map_err(anyhow::Error::msg)?;
        ada.leave().await;
        sidecar
            .wait_for(WAIT, |c| c.contains(&Call::PlayerDisconnect(id.clone())))
            .await
            .map_err(|e| anyhow::anyhow!("{e}\nserver log:\n{}", logged(&server)))?;

        // An operator's rate change keeps the label current.
        server.command("tick-rate 30")?;
        sidecar
            .wait_for(WAIT, |c| c.contains(&label("quiver-tick-hz", "30")))
            .await
            .map_err(|e| anyhow::anyhow!("{e}\nserver log:\n{}", logged(&server)))?;

        server.command("quit")?;
        let status = server.wait_exit(WAIT)?;
        assert!(status.success(), "{status}");
        let calls = sidecar.calls();
        assert_eq!(calls.last(), Some(&Call::Shutdown), "{calls:?}");
        assert_eq!(
            calls.iter().filter(|c| **c == Call::Shutdown).count(),
            1,
            "{calls:?}"
        );
        let connect = first(&calls, &Call::PlayerConnect(id.clone()));
        let disconnect = first(&calls, &Call::PlayerDisconnect(id.clone()));
        assert!(ready_at < connect && connect < disconnect, "{calls:?}");
        sidecar.stop().await;
        anyhow::Ok(())
    })
}

#[test]
fn the_match_ends_when_empty_and_agones_is_told() -> anyhow::Result<()> {
    let runtime = tokio::runtime::Runtime::new()?;
    let data = scratch_dir("agones-empty");
    runtime.block_on(async {
        let sidecar = Sidecar::start().await?;
        let port = sidecar.addr.port().to_string();
        let mut server = ServerProcess::start_with_env(
            &data,
            &["--agones", "--exit-when-empty", "1s"],
            &[("AGONES_SDK_GRPC_PORT", port.as_str())],
        )?;
        let mut ada = server.connect("ada", None).await?;
        welcomed_id(&mut ada).await?;
        ada.leave().await;
        let status = server.wait_exit(WAIT)?;
        assert!(status.success(), "{status}");
        let calls = sidecar.calls();
        assert_eq!(calls.last(), Some(&Call::Shutdown), "{calls:?}");
        sidecar.stop().await;
        anyhow::Ok(())
    })
}

#[test]
fn an_unreachable_sdk_server_is_an_error_at_start() -> anyhow::Result<()> {
    // A port where nothing listens.
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port()
        .to_string();
    let data = scratch_dir("agones-unreachable");
    let data_dir = data.to_str().unwrap_or_default();
    let (status, stdout, stderr) = support::run_server_with_env(
        &[
            "--bind",
            "127.0.0.1:0",
            "--data-dir",
            data_dir,
            "--agones",
            "--agones-timeout",
            "1s",
        ],
        &[("AGONES_SDK_GRPC_PORT", port.as_str())],
    )?;
    assert!(!status.success());
    assert!(!stdout.contains("listening:"), "{stdout}");
    let expected = format!("no Agones SDK server answered at localhost:{port} within 1 s");
    assert!(stderr.contains(&expected), "{stderr}");
    assert_eq!(stderr.matches("error:").count(), 1, "{stderr}");
    Ok(())
}
