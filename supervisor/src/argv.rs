//! The command line of each child: its subcommand with its own options ([`Invocation`]),
//! then the arguments every process of the run takes ([`RunArgs`]); a restart may add
//! [`restart_words`].

use std::path::{Path, PathBuf};

use tandem_messages::Role;
use tandem_runfiles::BridgeReport;
use tandem_runtime::{Mode, RunArgs};

/// A child's subcommand and its own options.
#[derive(Clone, Debug, PartialEq)]
pub enum Invocation {
    /// `logger --out FILE`: where the recording goes.
    Logger { out: PathBuf },
    /// `controller --robot NAME`.
    Controller { robot: String },
    /// `bridge`; deployed across hosts with its deployment, host and report.
    Bridge(Option<BridgeOptions>),
    /// `plant`, with `--paced-by-logger` when the logger sets its pace.
    Plant { paced_by_logger: bool },
    /// Any other role: its name alone (`coordinator`).
    Bare(Role),
}

/// `bridge --deploy FILE --host NAME --stats FILE`.
#[derive(Clone, Debug, PartialEq)]
pub struct BridgeOptions {
    /// The deployment file.
    pub deploy: PathBuf,
    /// This host's name in it.
    pub host: String,
    /// Where the bridge writes its report when it stops.
    pub stats: PathBuf,
}

impl Invocation {
    /// Its words, the subcommand first.
    pub fn words(&self) -> Vec<String> {
        let path = |p: &Path| p.display().to_string();
        match self {
            Self::Logger { out } => vec!["logger".into(), "--out".into(), path(out)],
            Self::Controller { robot } => {
                vec!["controller".into(), "--robot".into(), robot.clone()]
            }
            Self::Bridge(None) => vec!["bridge".into()],
            Self::Bridge(Some(b)) => vec![
                "bridge".into(),
                "--deploy".into(),
                path(&b.deploy),
                "--host".into(),
                b.host.clone(),
                "--stats".into(),
                path(&b.stats),
            ],
            Self::Plant { paced_by_logger } => {
                let mut v = vec!["plant".to_string()];
                if *paced_by_logger {
                    v.push("--paced-by-logger".into());
                }
                v
            }
            Self::Bare(role) => vec![role.to_string()],
        }
    }
}

/// What the children's command lines depend on.
#[derive(Clone, Debug)]
pub struct Argv {
    /// The run directory: the logger's recording and the bridge's report go there.
    pub run_dir: PathBuf,
    /// Deployed across hosts: the deployment file and this host's name.
    pub deploy: Option<(PathBuf, String)>,
    /// The logger sets the plant's pace (see [`logger_paces_plant`]).
    pub paced_plant: bool,
    /// The arguments every child gets.
    pub common: RunArgs,
}

impl Argv {
    /// What `role` is started as.
    pub fn invocation(&self, role: &Role) -> Invocation {
        match role {
            Role::Logger => Invocation::Logger {
                out: self.run_dir.join("run.mcap"),
            },
            Role::Controller(robot) => Invocation::Controller {
                robot: robot.clone(),
            },
            Role::Bridge => {
                Invocation::Bridge(self.deploy.as_ref().map(|(deploy, host)| BridgeOptions {
                    deploy: deploy.clone(),
                    host: host.clone(),
                    stats: self.run_dir.join(BridgeReport::FILE),
                }))
            }
            Role::Plant => Invocation::Plant {
                paced_by_logger: self.paced_plant,
            },
            other => Invocation::Bare(other.clone()),
        }
    }

    /// The subcommand and arguments of `role`.
    pub fn of(&self, role: &Role) -> Vec<String> {
        let mut v = self.invocation(role).words();
        v.extend(self.common.to_argv());
        v
    }
}

/// Whether the logger paces the plant: in lockstep with a recording, so that the
/// recording keeps every tick.
pub fn logger_paces_plant(mode: Mode, record: bool) -> bool {
    mode == Mode::Lockstep && record
}

/// What a restart adds to a child's command line: a plant resumes from its checkpoint.
/// The command line of the run's live view (`tandem launch --view`): `tandem view`.
pub fn view(run_dir: &Path, bind: &str) -> Vec<String> {
    vec![
        "view".to_string(),
        run_dir.display().to_string(),
        "--bind".to_string(),
        bind.to_string(),
    ]
}

pub fn restart_words(resume: bool) -> Vec<String> {
    if resume {
        vec!["--resume".into()]
    } else {
        Vec::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn argv(deploy: bool, paced_plant: bool) -> Argv {
        Argv {
            run_dir: "/r".into(),
            deploy: deploy.then(|| ("/d.toml".into(), "arm".into())),
            paced_plant,
            common: RunArgs {
                config: "/c.toml".into(),
                overrides: vec!["mission.dt=0.001".into()],
                run: "tdm1x0_".into(),
                run_root: "/tmp/tandem/tdm1x0_".into(),
                mode: Mode::Lockstep,
            },
        }
    }

    const COMMON: [&str; 10] = [
        "--config",
        "/c.toml",
        "--run",
        "tdm1x0_",
        "--run-root",
        "/tmp/tandem/tdm1x0_",
        "--mode",
        "lockstep",
        "--set",
        "mission.dt=0.001",
    ];

    /// The words of `role` before the common ones, which every child gets last.
    fn own(a: &Argv, role: &Role) -> Vec<String> {
        let v = a.of(role);
        let (own, common) = v.split_at(v.len() - COMMON.len());
        assert_eq!(common, COMMON, "{role}");
        own.to_vec()
    }

    #[test]
    fn each_role_gets_its_subcommand_and_options_then_the_common_arguments() {
        let a = argv(false, true);
        assert_eq!(own(&a, &Role::Logger), ["logger", "--out", "/r/run.mcap"]);
        assert_eq!(
            own(&a, &Role::controller("left")),
            ["controller", "--robot", "left"]
        );
        assert_eq!(own(&a, &Role::Coordinator), ["coordinator"]);
        assert_eq!(own(&a, &Role::Plant), ["plant", "--paced-by-logger"]);
        assert_eq!(own(&argv(false, false), &Role::Plant), ["plant"]);
        assert_eq!(own(&a, &Role::Bridge), ["bridge"]);
    }

    #[test]
    fn a_deployed_bridge_gets_its_deployment_host_and_report() {
        assert_eq!(
            own(&argv(true, false), &Role::Bridge),
            [
                "bridge",
                "--deploy",
                "/d.toml",
                "--host",
                "arm",
                "--stats",
                "/r/bridge.json"
            ]
        );
    }

    #[test]
    fn only_a_recorded_lockstep_run_paces_the_plant_by_the_logger() {
        assert!(logger_paces_plant(Mode::Lockstep, true));
        assert!(!logger_paces_plant(Mode::Lockstep, false));
        assert!(!logger_paces_plant(Mode::Realtime, true));
        assert!(!logger_paces_plant(Mode::Realtime, false));
    }

    #[test]
    fn a_restart_adds_resume_only_when_asked() {
        assert_eq!(restart_words(true), ["--resume"]);
        assert!(restart_words(false).is_empty());
    }
}
