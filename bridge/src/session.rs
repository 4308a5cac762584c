//! The Zenoh session of one host's bridge: what this deployment's file says (its
//! endpoints, its optional Zenoh file for TLS and access control) plus the settings the
//! bridge's latency depends on, which are always set.

use std::time::Duration;

use tandem_deploy::Host;
use thiserror::Error;

/// A Zenoh setting refused, or the host's Zenoh file unreadable.
#[derive(Debug, Error)]
pub enum SessionError {
    /// The host's `zenoh_config` file could not be read or parsed.
    #[error("zenoh config {path}: {message}")]
    File {
        /// The file.
        path: String,
        /// Zenoh's words.
        message: String,
    },
    /// Zenoh refused a setting.
    #[error("zenoh config {key} = {value}: {message}")]
    Setting {
        /// The setting's path.
        key: &'static str,
        /// Its value (json5).
        value: String,
        /// Zenoh's words.
        message: String,
    },
}

/// Zenoh's runtimes (`ZENOH_RUNTIME`): all of them on the one worker thread of `net`.
/// Zenoh's default spreads a sample's way over several threads (rx, tx, acc, app, net,
/// two of them for rx), and every hand-over between them is a wake-up: on two cores
/// that cost the bridge about half a core and the recording its CPU (docs/BENCHMARKS.md).
/// A `ZENOH_RUNTIME` in the environment wins.
pub const ZENOH_RUNTIME: &str =
    "(rx: (handover: net), acc: (handover: net), app: (handover: net), tx: (handover: net))";

/// Sets [`ZENOH_RUNTIME`] unless the environment has one. Call before any thread starts:
/// Zenoh reads it when its first runtime starts.
pub fn use_one_zenoh_thread() {
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        std::env::set_var("ZENOH_RUNTIME", ZENOH_RUNTIME);
    }
}

/// What the bridge always sets, over the host's own Zenoh file.
const ALWAYS: [(&str, &str); 5] = [
    ("mode", "\"peer\""),
    // The deployment names every endpoint.
    ("scouting/multicast/enabled", "false"),
    // Keep trying to reach the peers for as long as the run lasts.
    ("connect/timeout_ms", "-1"),
    ("connect/exit_on_failure", "false"),
    // A restarted peer is found again within 100 ms (Zenoh's default backs off to 4 s).
    (
        "connect/retry",
        "{period_init_ms: 10, period_max_ms: 100, period_increase_factor: 2}",
    ),
];

/// Over TCP: the low-latency transport writes a sample to the socket from the sending
/// thread, without the transmission pipeline's own thread: one wake-up less per sample.
/// It needs QoS off (the bridge uses no priorities) and samples within one batch (64 KiB;
/// the largest payload is a few KiB: see the tests). Not over TLS: there Zenoh 1.10's
/// low-latency transport stalled the run after its first samples (tested here).
const LOW_LATENCY: [(&str, &str); 2] = [
    ("transport/unicast/lowlatency", "true"),
    ("transport/unicast/qos/enabled", "false"),
];

/// Whether `host` takes [`LOW_LATENCY`]: every endpoint is plain TCP.
pub fn low_latency(host: &Host) -> bool {
    host.listen
        .iter()
        .chain(&host.connect)
        .all(|e| e.starts_with("tcp/"))
}

/// The Zenoh configuration of `host`: its own file if it names one, then its endpoints,
/// then [`ALWAYS`] (and [`LOW_LATENCY`] where it applies).
pub fn config_of(host: &Host) -> Result<zenoh::Config, SessionError> {
    let mut config = match &host.zenoh_config {
        Some(path) => zenoh::Config::from_file(path).map_err(|e| SessionError::File {
            path: path.display().to_string(),
            message: e.to_string(),
        })?,
        None => zenoh::Config::default(),
    };
    let endpoints = [
        ("listen/endpoints", json_list(&host.listen)),
        ("connect/endpoints", json_list(&host.connect)),
    ];
    let low = if low_latency(host) {
        &LOW_LATENCY[..]
    } else {
        &[]
    };
    let always = ALWAYS.iter().chain(low).map(|&(k, v)| (k, v.to_string()));
    for (key, value) in endpoints.into_iter().chain(always) {
        config
            .insert_json5(key, &value)
            .map_err(|e| SessionError::Setting {
                key,
                value: value.clone(),
                message: e.to_string(),
            })?;
    }
    Ok(config)
}

/// Zenoh's lease of `config` (`transport/link/tx/lease`, in ms): how long a silent peer's
/// session lives. Zenoh's default (10 s) if the setting cannot be read.
pub fn lease_of(config: &zenoh::Config) -> Duration {
    let ms = config
        .get_json("transport/link/tx/lease")
        .ok()
        .and_then(|v| v.parse::<u64>().ok());
    Duration::from_millis(ms.unwrap_or(DEFAULT_LEASE_MS))
}

/// Zenoh 1.10's default lease.
const DEFAULT_LEASE_MS: u64 = 10_000;

fn json_list(v: &[String]) -> String {
    let quoted: Vec<String> = v.iter().map(|s| format!("\"{s}\"")).collect();
    format!("[{}]", quoted.join(","))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_messages::{
        ControllerStatus, CoopRequest, CoopVelocity, MissionPhase, PlantState, ProcessEvent,
    };

    fn host(zenoh_config: Option<std::path::PathBuf>) -> Host {
        Host {
            name: "right".into(),
            processes: vec![],
            listen: vec!["tcp/127.0.0.1:7448".into()],
            connect: vec!["tcp/127.0.0.1:7447".into()],
            zenoh_config,
        }
    }

    fn get(c: &zenoh::Config, key: &str) -> String {
        c.get_json(key).unwrap()
    }

    #[test]
    fn the_session_is_a_low_latency_peer_on_the_deployments_endpoints() {
        let c = config_of(&host(None)).unwrap();
        assert_eq!(get(&c, "mode"), "\"peer\"");
        assert_eq!(get(&c, "listen/endpoints"), "[\"tcp/127.0.0.1:7448\"]");
        assert_eq!(get(&c, "connect/endpoints"), "[\"tcp/127.0.0.1:7447\"]");
        assert_eq!(get(&c, "transport/unicast/lowlatency"), "true");
        assert_eq!(get(&c, "transport/unicast/qos/enabled"), "false");
        assert_eq!(get(&c, "scouting/multicast/enabled"), "false");
    }

    #[test]
    fn over_tls_the_session_keeps_zenohs_usual_transport() {
        let mut h = host(None);
        h.connect = vec!["tls/127.0.0.1:7447".into()];
        assert!(!low_latency(&h));
        let c = config_of(&h).unwrap();
        assert_eq!(get(&c, "transport/unicast/lowlatency"), "false");
        assert_eq!(get(&c, "transport/unicast/qos/enabled"), "true");
    }

    #[test]
    fn a_hosts_zenoh_file_is_kept_under_the_bridges_own_settings() {
        let dir = std::env::temp_dir().join(format!("tandem-session-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("right.json5");
        let text = "{ transport: { unicast: { lowlatency: false, open_timeout: 2345 } } }";
        std::fs::write(&file, text).unwrap();
        let c = config_of(&host(Some(file.clone()))).unwrap();
        assert_eq!(get(&c, "transport/unicast/open_timeout"), "2345");
        assert_eq!(lease_of(&c), Duration::from_millis(DEFAULT_LEASE_MS));
        std::fs::write(&file, "{ transport: { link: { tx: { lease: 1500 } } } }").unwrap();
        let c = config_of(&host(Some(file.clone()))).unwrap();
        assert_eq!(lease_of(&c), Duration::from_millis(1500));
        assert_eq!(get(&c, "transport/unicast/lowlatency"), "true");
        std::fs::write(&file, "{ transport: ").unwrap();
        let e = config_of(&host(Some(file.clone()))).unwrap_err();
        assert!(e.to_string().contains("right.json5"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn every_payload_fits_in_one_low_latency_batch() {
        // The low-latency transport does not fragment: a sample must fit in one batch.
        let c = config_of(&host(None)).unwrap();
        let batch: usize = get(&c, "transport/link/tx/batch_size").parse().unwrap();
        let sizes = [
            std::mem::size_of::<PlantState>(),
            std::mem::size_of::<tandem_messages::Command>(),
            std::mem::size_of::<CoopRequest>(),
            std::mem::size_of::<CoopVelocity>(),
            std::mem::size_of::<MissionPhase>(),
            std::mem::size_of::<ControllerStatus>(),
            std::mem::size_of::<ProcessEvent>(),
        ];
        // Room for the key and Zenoh's own framing.
        assert!(
            sizes.iter().all(|&s| s + 1024 <= batch),
            "{sizes:?} vs {batch}"
        );
    }
}
