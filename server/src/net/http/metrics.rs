//! `/metrics` in the Prometheus text format (prometheus-client): the tick
//! loop's latest [`Published`] state encoded at each scrape by a collector
//! (so the loop only copies numbers, it never encodes), the tick-duration
//! histogram it observes, and the process's CPU time read at the scrape.
//!
//! Names are `quiver_*`; counters end in `_total` (the encoder adds it).

use std::fmt::Write as _;
use std::sync::Arc;

use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use prometheus_client::collector::Collector;
use prometheus_client::encoding::prometheus_text::{CONTENT_TYPE, encode};
use prometheus_client::encoding::{DescriptorEncoder, EncodeMetric};
use prometheus_client::metrics::counter::ConstCounter;
use prometheus_client::metrics::gauge::ConstGauge;
use prometheus_client::registry::{Registry, Unit};

use crate::net::telemetry::{Published, Telemetry};

/// The registry `/metrics` encodes.
#[derive(Debug)]
pub struct Metrics {
    registry: Registry,
}

impl Metrics {
    pub fn new(telemetry: &Telemetry) -> Self {
        let mut registry = Registry::default();
        registry.register_with_unit(
            "quiver_tick_duration",
            "Time of one tick call (the steps due and the snapshots they send)",
            Unit::Seconds,
            telemetry.tick_seconds(),
        );
        registry.register_collector(Box::new(ServerCollector {
            telemetry: telemetry.clone(),
        }));
        Self { registry }
    }

    /// The text exposition.
    pub fn encode(&self) -> Result<String, std::fmt::Error> {
        let mut text = String::new();
        encode(&mut text, &self.registry)?;
        Ok(text)
    }
}

pub(super) async fn scrape(State(metrics): State<Arc<Metrics>>) -> Response {
    match metrics.encode() {
        Ok(text) => ([(header::CONTENT_TYPE, CONTENT_TYPE)], text).into_response(),
        Err(_) => {
            let mut body = String::new();
            let _ = writeln!(body, "cannot encode the metrics");
            (StatusCode::INTERNAL_SERVER_ERROR, body).into_response()
        }
    }
}

/// Encodes the latest published state at each scrape.
#[derive(Debug)]
struct ServerCollector {
    telemetry: Telemetry,
}

impl Collector for ServerCollector {
    fn encode(&self, mut encoder: DescriptorEncoder) -> Result<(), std::fmt::Error> {
        let p = self.telemetry.latest();
        let e = &mut encoder;
        gauge(e, "quiver_players", "Players in the game", p.players as i64)?;
        gauge(
            e,
            "quiver_max_players",
            "Players the server takes",
            p.max_clients as i64,
        )?;
        let connecting = p.connections.saturating_sub(p.players) as i64;
        labelled_gauges(
            e,
            "quiver_connections",
            "Open connections by state",
            "state",
            &[("playing", p.players as i64), ("connecting", connecting)],
        )?;
        gauge(
            e,
            "quiver_tick_rate_hz",
            "Ticks per second",
            p.tick_hz.into(),
        )?;
        labelled_gauges(
            e,
            "quiver_particles",
            "The world's particles by whether they sleep (a sleeper costs the step nothing)",
            "state",
            &[
                ("awake", p.sleep.awake.into()),
                ("asleep", p.sleep.asleep.into()),
            ],
        )?;
        gauge(
            e,
            "quiver_ready",
            "1 while taking players",
            p.ready().into(),
        )?;
        counters(e, &p)?;
        process(e, &self.telemetry)
    }
}

/// The core's counters.
fn counters(e: &mut DescriptorEncoder, p: &Published) -> Result<(), std::fmt::Error> {
    let c = &p.counters;
    counter(e, "quiver_ticks", "Fixed steps run", c.ticks)?;
    counter(e, "quiver_joins", "Players welcomed", c.joins)?;
    counter(e, "quiver_leaves", "Players gone", c.leaves)?;
    counter(
        e,
        "quiver_tick_rate_changes",
        "Tick rate changes (operator or adaptive)",
        c.tick_rate_changes,
    )?;
    counter(
        e,
        "quiver_snapshot_datagrams",
        "Snapshot datagrams queued by the core",
        c.snapshot_datagrams,
    )?;
    counter(
        e,
        "quiver_snapshot_datagrams_sent",
        "Snapshot datagrams handed to QUIC",
        p.sent.datagrams,
    )?;
    counter(
        e,
        "quiver_snapshot_bytes",
        "Snapshot bytes handed to QUIC",
        p.sent.bytes,
    )?;
    counter(
        e,
        "quiver_snapshot_datagrams_backlogged",
        "Snapshot datagrams not queued: their connection's queue had not emptied for 250 ms",
        p.sent.backlogged,
    )?;
    counter(
        e,
        "quiver_datagrams_received",
        "Datagrams from clients",
        c.datagrams_received,
    )?;
    counter(
        e,
        "quiver_inputs_applied",
        "Inputs applied",
        c.inputs_applied,
    )?;
    labelled_counters(
        e,
        "quiver_rejections",
        "Joins refused and messages dropped, by reason",
        "reason",
        &[
            ("token_missing", c.tokens_missing),
            ("token_invalid", c.tokens_invalid),
            ("token_expired", c.tokens_expired),
            ("token_reused", c.tokens_reused),
            ("client_id_in_use", c.client_id_in_use),
            ("refused", c.refused),
            ("admin_refused", c.admin_refused),
            ("hello_timeout", c.hello_timeouts),
            ("idle_timeout", c.timeouts),
            ("datagram_malformed", c.datagrams_malformed),
            ("datagram_unexpected", c.datagrams_unexpected),
            ("control_malformed", c.control_malformed),
            ("input_invalid", c.inputs_invalid),
        ],
    )?;
    labelled_counters(
        e,
        "quiver_rate_limit_closes",
        "Connections closed for going past a budget",
        "limit",
        &[("flood", c.flood_kicks), ("garbage", c.garbage_kicks)],
    )
}

/// The process's CPU time and age.
fn process(e: &mut DescriptorEncoder, telemetry: &Telemetry) -> Result<(), std::fmt::Error> {
    if let Some(seconds) = quiver_flags::process::cpu_seconds() {
        let metric = ConstCounter::new(seconds);
        metric.encode(e.encode_descriptor(
            "process_cpu_seconds",
            "User and system CPU time of the server process",
            None,
            metric.metric_type(),
        )?)?;
    }
    let uptime = ConstGauge::new(telemetry.started().elapsed().as_secs_f64());
    uptime.encode(e.encode_descriptor(
        "quiver_uptime_seconds",
        "Time since the server started",
        None,
        uptime.metric_type(),
    )?)
}

fn gauge(e: &mut DescriptorEncoder, name: &str, help: &str, v: i64) -> std::fmt::Result {
    let metric = ConstGauge::new(v);
    metric.encode(e.encode_descriptor(name, help, None, metric.metric_type())?)
}

fn counter(e: &mut DescriptorEncoder, name: &str, help: &str, v: u64) -> std::fmt::Result {
    let metric = ConstCounter::new(v);
    metric.encode(e.encode_descriptor(name, help, None, metric.metric_type())?)
}

fn labelled_gauges(
    e: &mut DescriptorEncoder,
    name: &str,
    help: &str,
    label: &'static str,
    values: &[(&'static str, i64)],
) -> std::fmt::Result {
    let mut family = e.encode_descriptor(name, help, None, ConstGauge::new(0i64).metric_type())?;
    for &(value, v) in values {
        let labels = [(label, value)];
        ConstGauge::new(v).encode(family.encode_family(&labels)?)?;
    }
    Ok(())
}

fn labelled_counters(
    e: &mut DescriptorEncoder,
    name: &str,
    help: &str,
    label: &'static str,
    values: &[(&'static str, u64)],
) -> std::fmt::Result {
    let kind = ConstCounter::new(0u64).metric_type();
    let mut family = e.encode_descriptor(name, help, None, kind)?;
    for &(value, v) in values {
        let labels = [(label, value)];
        ConstCounter::new(v).encode(family.encode_family(&labels)?)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_exposition_names_every_family() {
        let telemetry = Telemetry::new(8);
        telemetry.observe_tick(std::time::Duration::from_micros(300));
        let text = Metrics::new(&telemetry).encode().expect("encodes");
        for line in [
            "quiver_players 0",
            "quiver_connections{state=\"connecting\"} 0",
            "quiver_ticks_total 0",
            "quiver_rejections_total{reason=\"token_reused\"} 0",
            "quiver_rate_limit_closes_total{limit=\"flood\"} 0",
            "quiver_tick_duration_seconds_count 1",
            "# TYPE process_cpu_seconds_total counter",
        ] {
            assert!(text.contains(line), "no `{line}` in\n{text}");
        }
    }
}
