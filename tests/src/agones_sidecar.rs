//! A test stand-in for the SDK server Agones runs beside each game server:
//! Agones's own `sdk.proto` (and the alpha player-tracking service) served
//! over real gRPC on loopback (tonic, the server side compiled from
//! `proto/` by `build.rs`), recording each call in the order it came. It
//! checks the protocol the `agones` crate speaks, not a cluster's behaviour.

use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::sync::{Notify, oneshot};
use tokio::task::JoinHandle;
use tokio_stream::Stream;
use tonic::{Request, Response, Status, Streaming};

#[allow(clippy::all, clippy::pedantic, missing_docs, unreachable_pub)]
pub mod proto {
    pub mod sdk {
        tonic::include_proto!("agones.dev.sdk");
        pub mod alpha {
            tonic::include_proto!("agones.dev.sdk.alpha");
        }
    }
}

use proto::sdk::alpha;
use proto::sdk::{self as sdk};

/// One call the sidecar took, in the order they came.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Call {
    GetGameServer,
    Ready,
    /// One message on the `Health` stream.
    Health,
    SetLabel {
        key: String,
        value: String,
    },
    SetPlayerCapacity(i64),
    PlayerConnect(String),
    PlayerDisconnect(String),
    Shutdown,
}

/// The calls so far, and a way to wait for the next.
#[derive(Debug, Default)]
struct Log {
    calls: Mutex<Vec<Call>>,
    changed: Notify,
}

impl Log {
    fn push(&self, call: Call) {
        self.calls
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(call);
        self.changed.notify_waiters();
    }

    fn snapshot(&self) -> Vec<Call> {
        self.calls.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

/// A running sidecar.
#[derive(Debug)]
pub struct Sidecar {
    pub addr: SocketAddr,
    log: Arc<Log>,
    stop: Option<oneshot::Sender<()>>,
    task: Option<JoinHandle<()>>,
}

impl Sidecar {
    /// Serves the SDK on 127.0.0.1 at any free port.
    pub async fn start() -> std::io::Result<Self> {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
        let addr = listener.local_addr()?;
        let log = Arc::new(Log::default());
        let (stop, stopped) = oneshot::channel::<()>();
        let incoming = tokio_stream::wrappers::TcpListenerStream::new(listener);
        let service = Service { log: log.clone() };
        let router = tonic::transport::Server::builder()
            .add_service(sdk::sdk_server::SdkServer::new(service.clone()))
            .add_service(alpha::sdk_server::SdkServer::new(service));
        let task = tokio::spawn(async move {
            let _ = router
                .serve_with_incoming_shutdown(incoming, async {
                    let _ = stopped.await;
                })
                .await;
        });
        Ok(Self {
            addr,
            log,
            stop: Some(stop),
            task: Some(task),
        })
    }

    /// Every call so far, oldest first.
    pub fn calls(&self) -> Vec<Call> {
        self.log.snapshot()
    }

    /// Waits (at most `timeout`) until `done` holds for the calls; the calls
    /// then, or an error naming what was seen.
    pub async fn wait_for(
        &self,
        timeout: Duration,
        done: impl Fn(&[Call]) -> bool,
    ) -> Result<Vec<Call>, String> {
        let waiting = async {
            loop {
                let changed = self.log.changed.notified();
                let calls = self.calls();
                if done(&calls) {
                    return calls;
                }
                changed.await;
            }
        };
        tokio::time::timeout(timeout, waiting)
            .await
            .map_err(|_| format!("not within {timeout:?}; calls: {:?}", self.calls()))
    }

    /// Stops serving.
    pub async fn stop(mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(task) = self.task.take() {
            let _ = tokio::time::timeout(Duration::from_secs(5), task).await;
        }
    }
}

impl Drop for Sidecar {
    fn drop(&mut self) {
        if let Some(task) = &self.task {
            task.abort();
        }
    }
}

#[derive(Clone, Debug)]
struct Service {
    log: Arc<Log>,
}

type Answer<T> = Result<Response<T>, Status>;

#[tonic::async_trait]
impl sdk::sdk_server::Sdk for Service {
    async fn ready(&self, _: Request<sdk::Empty>) -> Answer<sdk::Empty> {
        self.log.push(Call::Ready);
        Ok(Response::new(sdk::Empty {}))
    }

    async fn allocate(&self, _: Request<sdk::Empty>) -> Answer<sdk::Empty> {
        Err(Status::unimplemented(
            "the game server does not allocate itself",
        ))
    }

    async fn shutdown(&self, _: Request<sdk::Empty>) -> Answer<sdk::Empty> {
        self.log.push(Call::Shutdown);
        Ok(Response::new(sdk::Empty {}))
    }

    async fn health(&self, request: Request<Streaming<sdk::Empty>>) -> Answer<sdk::Empty> {
        let mut stream = request.into_inner();
        while let Some(ping) = stream.message().await? {
            let sdk::Empty {} = ping;
            self.log.push(Call::Health);
        }
        Ok(Response::new(sdk::Empty {}))
    }

    async fn get_game_server(&self, _: Request<sdk::Empty>) -> Answer<sdk::GameServer> {
        self.log.push(Call::GetGameServer);
        Ok(Response::new(sdk::GameServer::default()))
    }

    type WatchGameServerStream =
        Pin<Box<dyn Stream<Item = Result<sdk::GameServer, Status>> + Send + 'static>>;

    async fn watch_game_server(
        &self,
        _: Request<sdk::Empty>,
    ) -> Answer<Self::WatchGameServerStream> {
        Err(Status::unimplemented("not watched in these tests"))
    }

    async fn set_label(&self, request: Request<sdk::KeyValue>) -> Answer<sdk::Empty> {
        let sdk::KeyValue { key, value } = request.into_inner();
        self.log.push(Call::SetLabel { key, value });
        Ok(Response::new(sdk::Empty {}))
    }

    async fn set_annotation(&self, _: Request<sdk::KeyValue>) -> Answer<sdk::Empty> {
        Err(Status::unimplemented("the server sets no annotations"))
    }

    async fn reserve(&self, _: Request<sdk::Duration>) -> Answer<sdk::Empty> {
        Err(Status::unimplemented("the server does not reserve itself"))
    }
}

#[tonic::async_trait]
impl alpha::sdk_server::Sdk for Service {
    async fn player_connect(&self, request: Request<alpha::PlayerId>) -> Answer<alpha::Bool> {
        self.log
            .push(Call::PlayerConnect(request.into_inner().player_id));
        Ok(Response::new(alpha::Bool { bool: true }))
    }

    async fn player_disconnect(&self, request: Request<alpha::PlayerId>) -> Answer<alpha::Bool> {
        self.log
            .push(Call::PlayerDisconnect(request.into_inner().player_id));
        Ok(Response::new(alpha::Bool { bool: true }))
    }

    async fn set_player_capacity(&self, request: Request<alpha::Count>) -> Answer<alpha::Empty> {
        self.log
            .push(Call::SetPlayerCapacity(request.into_inner().count));
        Ok(Response::new(alpha::Empty {}))
    }

    async fn get_player_capacity(&self, _: Request<alpha::Empty>) -> Answer<alpha::Count> {
        Err(Status::unimplemented("not read in these tests"))
    }

    async fn get_player_count(&self, _: Request<alpha::Empty>) -> Answer<alpha::Count> {
        Err(Status::unimplemented("not read in these tests"))
    }

    async fn is_player_connected(&self, _: Request<alpha::PlayerId>) -> Answer<alpha::Bool> {
        Err(Status::unimplemented("not read in these tests"))
    }

    async fn get_connected_players(&self, _: Request<alpha::Empty>) -> Answer<alpha::PlayerIdList> {
        Err(Status::unimplemented("not read in these tests"))
    }
}
