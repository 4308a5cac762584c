//! `tandem view`: a running stack served on the Foxglove WebSocket protocol, read by a
//! client that speaks it (tungstenite), as Foxglove and Lichtblick would.

use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

use crate::common::{assert_same_as_sim, launch, realtime_slot, run_dir, summary};

pub(crate) type Socket = WebSocket<MaybeTlsStream<TcpStream>>;

/// Starts `tandem view DIR --bind 127.0.0.1:0` once the run is up; its port.
fn view_of(dir: &std::path::Path) -> (Child, u16) {
    crate::common::run_info(dir);
    serve(dir)
}

/// `tandem view WHAT --bind 127.0.0.1:0`, and the port it printed.
fn serve(what: &std::path::Path) -> (Child, u16) {
    let mut view = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("view")
        .arg(what)
        .args(["--bind", "127.0.0.1:0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(view.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let port = line
        .split("ws://127.0.0.1:")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("no address in {line:?}"));
    (view, port)
}

/// A client offering `protocols`.
fn connect(port: u16, protocols: &str) -> Result<(Socket, String), tungstenite::Error> {
    let mut request = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", protocols.parse().unwrap());
    let (socket, response) = tungstenite::connect(request)?;
    let chosen = response.headers()["Sec-WebSocket-Protocol"]
        .to_str()
        .unwrap()
        .to_string();
    Ok((socket, chosen))
}

/// The next JSON text message with op `op`.
fn next_op(socket: &mut Socket, op: &str) -> Value {
    loop {
        if let Message::Text(t) = socket.read().unwrap() {
            let v: Value = serde_json::from_str(&t).unwrap();
            if v["op"] == op {
                return v;
            }
        }
    }
}

/// A binary message: its opcode and the bytes after it.
fn binary(socket: &mut Socket) -> Option<(u8, Vec<u8>)> {
    match socket.read().unwrap() {
        Message::Binary(b) => Some((b[0], b[1..].to_vec())),
        _ => None,
    }
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

/// The pose of `frame` in `root` composed from one `/tf` message: a 4x4 matrix.
fn pose_in(tf: &Value, root: &str, frame: &str) -> nalgebra::Matrix4<f64> {
    let mut by_child = HashMap::new();
    for t in tf["transforms"].as_array().unwrap() {
        by_child.insert(t["child_frame_id"].as_str().unwrap().to_string(), t.clone());
    }
    let mut m = nalgebra::Matrix4::identity();
    let mut f = frame.to_string();
    while f != root {
        let t = &by_child[&f];
        let v = |k: &str| t["translation"][k].as_f64().unwrap();
        let r = |k: &str| t["rotation"][k].as_f64().unwrap();
        let q = nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
            r("w"),
            r("x"),
            r("y"),
            r("z"),
        ));
        let iso =
            nalgebra::Isometry3::from_parts(nalgebra::Translation3::new(v("x"), v("y"), v("z")), q);
        m = iso.to_homogeneous() * m;
        f = t["parent_frame_id"].as_str().unwrap().to_string();
    }
    m
}

/// `tandem kin panda --frame link7` at `q`: the pose in the base.
fn kin_link7(q: &[f64]) -> nalgebra::Matrix4<f64> {
    let q: Vec<String> = q.iter().map(|x| format!("{x:e}")).collect();
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args([
            "kin",
            "panda",
            "--frame",
            "link7",
            "--json",
            "--q",
            &q.join(","),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut m = nalgebra::Matrix4::identity();
    for i in 0..3 {
        m[(i, 3)] = v["position"][i].as_f64().unwrap();
        for j in 0..3 {
            m[(i, j)] = v["rotation"][i][j].as_f64().unwrap();
        }
    }
    m
}

/// What one client saw of `/tf` and `/plant/state` in `window` of wall time.
pub(crate) struct Seen {
    tf: Vec<(u64, Value)>,
    pub(crate) states: HashMap<u64, Value>,
    wall: Duration,
}

pub(crate) fn watch(
    socket: &mut Socket,
    channels: &HashMap<String, u64>,
    window: Duration,
) -> Seen {
    let sub = json!({"op": "subscribe", "subscriptions": [
        {"id": 1, "channelId": channels["/tf"]},
        {"id": 2, "channelId": channels["/plant/state"]},
    ]});
    socket.send(Message::text(sub.to_string())).unwrap();
    let start = Instant::now();
    let mut seen = Seen {
        tf: Vec::new(),
        states: HashMap::new(),
        wall: Duration::ZERO,
    };
    while start.elapsed() < window {
        let Some((1, b)) = binary(socket) else {
            continue;
        };
        let time = u64::from_le_bytes(b[4..12].try_into().unwrap());
        let payload: Value = serde_json::from_slice(&b[12..]).unwrap();
        match u32_at(&b, 0) {
            1 => seen.tf.push((time, payload)),
            _ => {
                seen.states.insert(time, payload);
            }
        }
    }
    seen.wall = start.elapsed();
    seen
}

/// [`handshake`] once a view listens on `port` (it starts with its run).
pub(crate) fn handshake_when_up(port: u16) -> (Socket, HashMap<String, u64>) {
    let until = Instant::now() + Duration::from_secs(30);
    while TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(Instant::now() < until, "no view on port {port}");
        std::thread::sleep(Duration::from_millis(50));
    }
    handshake(port)
}

/// The handshake of `foxglove.sdk.v1`: the server's info and every advertised channel.
fn handshake(port: u16) -> (Socket, HashMap<String, u64>) {
    // The legacy subprotocol alone is refused; the SDK's is chosen.
    assert!(connect(port, "foxglove.websocket.v1").is_err());
    let (mut socket, chosen) = connect(port, "foxglove.sdk.v1").unwrap();
    assert_eq!(chosen, "foxglove.sdk.v1");
    let info = next_op(&mut socket, "serverInfo");
    let caps: Vec<&str> = info["capabilities"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert!(
        caps.contains(&"time") && caps.contains(&"assets"),
        "{caps:?}"
    );
    let advertised = next_op(&mut socket, "advertise");
    let channels: HashMap<String, u64> = advertised["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["topic"].as_str().unwrap().to_string(),
                c["id"].as_u64().unwrap(),
            )
        })
        .collect();
    for topic in [
        "/plant/state",
        "/tf",
        "/scene",
        "/events",
        "/command/left",
        "/coop/velocity",
    ] {
        assert!(
            channels.contains_key(topic),
            "{topic} not advertised: {channels:?}"
        );
    }
    (socket, channels)
}

/// Link 7 of the newest `/tf` is where `tandem kin` puts it for the state of its time.
pub(crate) fn assert_link7_is_kins(seen: &Seen) {
    let (time, tf) = seen
        .tf
        .iter()
        .rev()
        .find(|(t, _)| seen.states.contains_key(t))
        .expect("a /tf and a state of one time");
    let q: Vec<f64> = seen.states[time]["robots"][0]["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let got = pose_in(tf, "left/panda_link0", "left/panda_link7");
    let want = kin_link7(&q);
    assert!((got - want).abs().max() < 1e-9, "{got} vs {want}");
}

/// A fetch-asset request's answer: status, error text, bytes of data.
fn fetch(socket: &mut Socket, id: u32, uri: &str) -> (u8, String, usize) {
    let req = json!({"op": "fetchAsset", "uri": uri, "requestId": id});
    socket.send(Message::text(req.to_string())).unwrap();
    loop {
        if let Some((4, b)) = binary(socket) {
            if u32_at(&b, 0) == id {
                let len = u32_at(&b, 5) as usize;
                let error = String::from_utf8_lossy(&b[9..9 + len]).into_owned();
                return (b[4], error, b.len() - 9 - len);
            }
        }
    }
}

#[test]
fn a_live_view_serves_the_run_to_a_foxglove_client() {
    let _rt = realtime_slot();
    let dir = run_dir("view", "live");
    let args = ["--mode", "realtime", "--no-record"];
    let stack = launch("cooperative", &dir, &args).spawn().unwrap();
    let (view, port) = view_of(&dir);
    let (mut socket, channels) = handshake(port);
    // A second view on the taken port is a clear error.
    let taken = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("view")
        .arg(&dir)
        .args(["--bind", &format!("127.0.0.1:{port}")])
        .output()
        .unwrap();
    assert_eq!(taken.status.code(), Some(2));
    let err = String::from_utf8_lossy(&taken.stderr);
    assert!(
        err.contains(&format!("serving on 127.0.0.1:{port}")),
        "{err}"
    );

    let seen = watch(&mut socket, &channels, Duration::from_secs(3));
    // At most 30 /tf and 100 states a second (plus the first), and the stream is live.
    let wall = seen.wall.as_secs_f64();
    let tf = seen.tf.len() as f64;
    assert!(
        tf >= 10.0 && tf <= 30.0 * wall + 1.0,
        "{tf} /tf in {wall} s"
    );
    assert!(seen.states.len() as f64 <= 100.0 * wall + 1.0);
    assert_link7_is_kins(&seen);

    // An asset of the robot's model is served; a path out of the assets is refused.
    let (status, _, bytes) = fetch(&mut socket, 7, "package://tandem/robots/left.urdf");
    assert_eq!((status, bytes > 10_000), (0, true));
    let outside = "package://tandem/panda_description/../../Cargo.toml";
    let (status, error, _) = fetch(&mut socket, 8, outside);
    assert_eq!(status, 1);
    assert!(error.contains("outside the view's assets"), "{error}");
    drop(socket);

    let out = stack.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The view ends with the run.
    let view = view.wait_with_output().unwrap();
    assert!(
        view.status.success(),
        "{}",
        String::from_utf8_lossy(&view.stderr)
    );
}

#[test]
fn a_lockstep_run_with_a_view_still_equals_tandem_sim() {
    let dir = run_dir("view", "lockstep");
    let out = launch("cooperative", &dir, &["--view", "127.0.0.1:0"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("[observer.view] tandem view: run"),
        "the view started: {err}"
    );
    assert_same_as_sim("cooperative", &summary(&dir));
}

#[test]
fn a_view_of_no_run_or_a_bad_address_is_a_clear_error() {
    let dir = run_dir("view", "none");
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("view")
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no running run"));
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(["view", "x", "--bind", "localhost"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected ADDR:PORT"));
}

/// The log times of the `/tf` messages one client gets from the view on `port` in
/// `window` of wall time.
fn tf_times(port: u16, window: Duration) -> Vec<u64> {
    let (mut socket, channels) = handshake_when_up(port);
    let sub =
        json!({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": channels["/tf"]}]});
    socket.send(Message::text(sub.to_string())).unwrap();
    if let MaybeTlsStream::Plain(s) = socket.get_mut() {
        // Reads return while nothing comes (the view holds at the end).
        s.set_read_timeout(Some(Duration::from_millis(100)))
            .unwrap();
    }
    let start = Instant::now();
    let mut times = Vec::new();
    while start.elapsed() < window {
        match socket.read() {
            Ok(Message::Binary(b)) if b[0] == 1 => {
                times.push(u64::from_le_bytes(b[5..13].try_into().unwrap()));
            }
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => panic!("{e}"),
        }
    }
    times
}

#[test]
fn a_finished_run_plays_once_in_order_and_then_holds() {
    let dir = run_dir("view", "file");
    // A short run (the mission need not complete): 1 s of simulated time.
    let _ = launch("cooperative", &dir, &["--set", "mission.max_time_s=1"])
        .output()
        .unwrap();
    let file = dir.join("run.mcap");
    assert!(file.is_file());
    let (mut view, port) = serve(&file);
    // Three times the recording: a view that looped would start over twice.
    let times = tf_times(port, Duration::from_secs(3));
    let _ = view.kill();
    let _ = view.wait();
    assert!(times.len() > 10, "{} /tf messages", times.len());
    assert!(
        times.windows(2).all(|w| w[0] <= w[1]),
        "a connected client's time ran backwards: {times:?}"
    );
    let (first, last) = (times[0], *times.last().unwrap());
    assert!(first < 100_000_000, "played from the start: {first} ns");
    assert!(last > 900_000_000, "played to the end: {last} ns");
}
