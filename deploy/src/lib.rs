//! The deployment file: which host runs which processes of a run, and each host's Zenoh
//! endpoints. Separate from the mission: the same mission runs on one host or several,
//! and the mission knows nothing of processes or transport. Errors point into the file
//! (file:line:column, key, what was expected) with the mission's error type.
#![warn(missing_docs)]

use std::path::Path;

use serde::Deserialize;
use tandem_messages::Role;
use tandem_missions::{read_config, ConfigError, Source};
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDeploy {
    deploy: RawHeader,
    hosts: Vec<Spanned<RawHost>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHeader {
    name: Spanned<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHost {
    name: Spanned<String>,
    processes: Vec<Spanned<String>>,
    #[serde(default)]
    listen: Vec<Spanned<String>>,
    #[serde(default)]
    connect: Vec<Spanned<String>>,
    #[serde(default)]
    zenoh_config: Option<Spanned<String>>,
}

/// One host of a deployment.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Host {
    /// Its name (`--host NAME`).
    pub name: String,
    /// The processes it runs (its supervisor and bridge besides).
    pub processes: Vec<Role>,
    /// Zenoh endpoints its bridge listens on (`tcp/ADDR:PORT`).
    pub listen: Vec<String>,
    /// Zenoh endpoints its bridge connects to.
    pub connect: Vec<String>,
    /// A Zenoh configuration file the bridge starts from (TLS, access control; relative
    /// paths are from the deployment file's directory); the deployment's endpoints and
    /// the bridge's own settings are applied on top (docs/DEPLOY.md).
    pub zenoh_config: Option<std::path::PathBuf>,
}

/// A deployment: the hosts of a run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Deploy {
    /// The deployment's name: the first part of every key on the wire, so that two
    /// deployments on one network never mix.
    pub name: String,
    /// The hosts, in file order.
    pub hosts: Vec<Host>,
    /// File name and the spans of each host's `processes` entries, for [`Deploy::check`].
    file: String,
    text: String,
    spans: Vec<Vec<std::ops::Range<usize>>>,
    hosts_span: std::ops::Range<usize>,
}

/// A name (deployment or host): letters, digits, `_` and `-`, as in a Zenoh key.
fn valid_name(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

/// A Zenoh endpoint every build speaks: `tcp/HOST:PORT` or `tls/HOST:PORT`, with a port
/// another host can connect to (not 0, which lets the system pick one).
fn valid_endpoint(s: &str) -> bool {
    let Some((proto, addr)) = s.split_once('/') else {
        return false;
    };
    let Some((host, port)) = addr.rsplit_once(':') else {
        return false;
    };
    let port = port.parse::<u16>().unwrap_or(0);
    matches!(proto, "tcp" | "tls") && !host.is_empty() && port != 0
}

impl Deploy {
    /// Reads and checks a deployment file.
    pub fn load(path: impl AsRef<Path>) -> Result<Deploy, ConfigError> {
        let (name, text) = read_config(path.as_ref())?;
        Self::parse(&text, &name)
    }

    /// Checks deployment `text` (named `file` in errors).
    pub fn parse(text: &str, file: &str) -> Result<Deploy, ConfigError> {
        let dir = Path::new(file).parent().unwrap_or(Path::new(""));
        let src = Source { name: file, text };
        let raw: RawDeploy = toml::from_str(text).map_err(|e| src.toml_error(&e))?;
        let name = raw.deploy.name;
        if !valid_name(name.get_ref()) {
            return Err(src.error(
                name.span(),
                "deploy.name",
                "expected a name of letters, digits, `_` and `-`",
            ));
        }
        let mut hosts: Vec<Host> = Vec::new();
        let mut spans = Vec::new();
        let mut placed: Vec<(Role, String)> = Vec::new();
        for h in &raw.hosts {
            let (mut host, s) = compile_host(h.get_ref(), src, &hosts, &mut placed)?;
            host.zenoh_config = host.zenoh_config.map(|p| dir.join(p));
            hosts.push(host);
            spans.push(s);
        }
        let hosts_span = raw.hosts.first().map_or(0..0, |h| h.span());
        if hosts.len() < 2 {
            return Err(src.error(
                hosts_span,
                "hosts",
                "expected at least two [[hosts]] (one host needs no deployment)",
            ));
        }
        if !hosts.iter().any(|h| h.processes.contains(&Role::Plant)) {
            return Err(src.error(hosts_span, "hosts", "no host runs the plant"));
        }
        Ok(Deploy {
            name: name.into_inner(),
            hosts,
            file: file.to_string(),
            text: text.to_string(),
            spans,
            hosts_span,
        })
    }

    /// The host called `name`.
    pub fn host(&self, name: &str) -> Option<&Host> {
        self.hosts.iter().find(|h| h.name == name)
    }

    /// The host that runs `role` (the supervisor and the bridge run on every host: None).
    pub fn host_of(&self, role: &Role) -> Option<&Host> {
        self.hosts.iter().find(|h| h.processes.contains(role))
    }

    /// The host that runs the plant (it writes the run's summary).
    pub fn plant_host(&self) -> &Host {
        self.host_of(&Role::Plant)
            .expect("checked at parse: a host runs the plant")
    }

    /// Checks the deployment against a run's processes (`processes`, without supervisor):
    /// each runs on exactly one host, and no host names a process the run does not have.
    pub fn check(&self, processes: &[Role]) -> Result<(), ConfigError> {
        let src = Source {
            name: &self.file,
            text: &self.text,
        };
        for (h, spans) in self.hosts.iter().zip(&self.spans) {
            for (r, span) in h.processes.iter().zip(spans) {
                if !processes.contains(r) {
                    let names: Vec<String> = processes.iter().map(Role::to_string).collect();
                    return Err(src.error(
                        span.clone(),
                        format!("hosts.{}.processes", h.name),
                        format!(
                            "`{r}` is no process of this run (expected one of {})",
                            names.join(", ")
                        ),
                    ));
                }
            }
        }
        if let Some(missing) = processes.iter().find(|r| self.host_of(r).is_none()) {
            return Err(src.error(
                self.hosts_span.clone(),
                "hosts",
                format!("no host runs `{missing}`: every process of the run needs one"),
            ));
        }
        Ok(())
    }
}

/// One `[[hosts]]` entry, checked against the hosts before it.
fn compile_host(
    h: &RawHost,
    src: Source,
    before: &[Host],
    placed: &mut Vec<(Role, String)>,
) -> Result<(Host, Vec<std::ops::Range<usize>>), ConfigError> {
    let name = h.name.get_ref();
    if !valid_name(name) {
        return Err(src.error(
            h.name.span(),
            "hosts.name",
            "expected a name of letters, digits, `_` and `-`",
        ));
    }
    if before.iter().any(|o| &o.name == name) {
        return Err(src.error(
            h.name.span(),
            "hosts.name",
            format!("host `{name}` is named twice"),
        ));
    }
    let key = |field: &str| format!("hosts.{name}.{field}");
    let mut processes = Vec::new();
    let mut spans = Vec::new();
    for p in &h.processes {
        let role: Role = p
            .get_ref()
            .parse()
            .map_err(|e| src.error(p.span(), key("processes"), format!("{e}")))?;
        if matches!(role, Role::Supervisor | Role::Bridge | Role::Observer(_)) {
            return Err(src.error(
                p.span(),
                key("processes"),
                format!("`{role}` runs on every host by itself: expected plant, coordinator, logger or controller.NAME"),
            ));
        }
        if let Some((_, other)) = placed.iter().find(|(r, _)| *r == role) {
            return Err(src.error(
                p.span(),
                key("processes"),
                format!("`{role}` already runs on host `{other}`"),
            ));
        }
        placed.push((role.clone(), name.clone()));
        processes.push(role);
        spans.push(p.span());
    }
    for (field, list) in [("listen", &h.listen), ("connect", &h.connect)] {
        if let Some(bad) = list.iter().find(|e| !valid_endpoint(e.get_ref())) {
            return Err(src.error(
                bad.span(),
                key(field),
                format!(
                    "`{}` is no endpoint: expected `tcp/ADDRESS:PORT` or `tls/ADDRESS:PORT` \
                     with a PORT from 1 to 65535",
                    bad.get_ref()
                ),
            ));
        }
    }
    for e in &h.listen {
        if let Some(other) = before.iter().find(|o| o.listen.contains(e.get_ref())) {
            return Err(src.error(
                e.span(),
                key("listen"),
                format!(
                    "`{}`: host `{}` listens there already",
                    e.get_ref(),
                    other.name
                ),
            ));
        }
    }
    if h.listen.is_empty() && h.connect.is_empty() {
        return Err(src.error(
            h.name.span(),
            key("listen"),
            "a host needs an endpoint to listen on or to connect to",
        ));
    }
    let strings = |v: &[Spanned<String>]| v.iter().map(|e| e.get_ref().clone()).collect();
    Ok((
        Host {
            name: name.clone(),
            processes,
            listen: strings(&h.listen),
            connect: strings(&h.connect),
            zenoh_config: h.zenoh_config.as_ref().map(|p| p.get_ref().into()),
        },
        spans,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[deploy]
name = "two_hosts"

[[hosts]]
name = "base"
processes = ["plant", "coordinator", "logger", "controller.left"]
listen = ["tcp/127.0.0.1:7447"]

[[hosts]]
name = "right"
processes = ["controller.right"]
connect = ["tcp/127.0.0.1:7447"]
"#;

    fn err(text: &str) -> ConfigError {
        Deploy::parse(text, "d.toml").unwrap_err()
    }

    #[test]
    fn a_good_file_maps_every_process_to_its_host() {
        let d = Deploy::parse(GOOD, "d.toml").unwrap();
        assert_eq!(d.name, "two_hosts");
        assert_eq!(d.plant_host().name, "base");
        assert_eq!(d.host_of(&Role::controller("right")).unwrap().name, "right");
        assert_eq!(d.host("right").unwrap().connect, ["tcp/127.0.0.1:7447"]);
        assert_eq!(d.host("base").unwrap().zenoh_config, None);
        let tls = GOOD.replace(
            "name = \"right\"\n",
            "name = \"right\"\nzenoh_config = \"right.json5\"\n",
        );
        let d = Deploy::parse(&tls, "configs/deploy/d.toml").unwrap();
        assert_eq!(
            d.host("right").unwrap().zenoh_config.as_deref(),
            Some(Path::new("configs/deploy/right.json5"))
        );
        let all = [
            Role::Logger,
            Role::Coordinator,
            Role::controller("left"),
            Role::controller("right"),
            Role::Plant,
        ];
        assert!(d.check(&all).is_ok());
    }

    #[test]
    fn errors_say_where_which_key_and_what_was_expected() {
        let e = err(&GOOD.replace("controller.right\"]", "controller.left\"]"));
        assert_eq!((e.line, e.key.as_str()), (12, "hosts.right.processes"));
        assert!(e.message.contains("already runs on host `base`"), "{e}");
        let e = err(&GOOD.replace("tcp/127.0.0.1:7447\"]\n\n", "udp/127.0.0.1\"]\n\n"));
        assert_eq!((e.line, e.column), (8, 11));
        assert!(
            e.to_string()
                .starts_with("d.toml:8:11: hosts.base.listen: "),
            "{e}"
        );
        let e = err(&GOOD.replace("\"logger\"", "\"loger\""));
        assert_eq!(e.line, 7);
        assert!(e.message.contains("not a process role"), "{e}");
        let e = err(&GOOD.replace("\"plant\", ", "\"bridge\", "));
        assert!(e.message.contains("runs on every host"), "{e}");
        let e = err(&GOOD.replace("name = \"right\"", "name = \"base\""));
        assert!(e.message.contains("named twice"), "{e}");
        let e = err(&GOOD.replace("connect =", "conect ="));
        assert_eq!(e.line, 13);
        let e = err(&GOOD.replace("\"plant\", ", ""));
        assert!(e.message.contains("no host runs the plant"), "{e}");
        for port in ["0", "65536", "x"] {
            let e =
                err(&GOOD.replace("127.0.0.1:7447\"]\n\n", &format!("127.0.0.1:{port}\"]\n\n")));
            assert_eq!((e.line, e.key.as_str()), (8, "hosts.base.listen"), "{port}");
            assert!(e.message.contains("with a PORT from 1 to 65535"), "{e}");
        }
        let twice = GOOD.replace(
            "connect = [",
            "listen = [\"tcp/127.0.0.1:7447\"]\nconnect = [",
        );
        let e = err(&twice);
        assert_eq!((e.line, e.key.as_str()), (13, "hosts.right.listen"));
        assert!(
            e.message.contains("host `base` listens there already"),
            "{e}"
        );
    }

    #[test]
    fn the_file_is_checked_against_the_runs_processes() {
        let d = Deploy::parse(GOOD, "d.toml").unwrap();
        let central = [Role::Logger, Role::controller("central"), Role::Plant];
        let e = d.check(&central).unwrap_err();
        assert!(e.message.contains("`coordinator` is no process"), "{e}");
        assert_eq!(e.line, 7);
        let more = [
            Role::Logger,
            Role::Coordinator,
            Role::controller("left"),
            Role::controller("right"),
            Role::controller("third"),
            Role::Plant,
        ];
        let e = d.check(&more).unwrap_err();
        assert!(e.message.contains("no host runs `controller.third`"), "{e}");
    }
}
