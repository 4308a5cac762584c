//! This host of a deployment across hosts (`--deploy`, `--host`).

use std::path::PathBuf;

use anyhow::{Context, Result};
use tandem_deploy::Deploy;
use tandem_missions::{ConfigError, Mission};
use tandem_runtime::Topology;

use crate::Args;

/// This host of a deployment across hosts.
pub struct OnHost {
    /// The deployment file (absolute: the bridge gets it).
    pub path: PathBuf,
    /// Which host runs which processes.
    pub deploy: Deploy,
    /// This host's name.
    pub name: String,
}

impl OnHost {
    /// The deployment of `args`, checked against the run's processes (the logger counts
    /// as one even with --no-record: the file is the run's, not the launch's).
    pub fn of(args: &Args, mission: &Mission) -> Result<Option<Self>> {
        let (Some(path), Some(name)) = (&args.deploy, &args.host) else {
            return Ok(None);
        };
        let path = std::fs::canonicalize(path).with_context(|| format!("{}", path.display()))?;
        let deploy = Deploy::load(&path)?;
        deploy.check(&Topology::of(mission).start_order(true))?;
        if deploy.host(name).is_none() {
            let names: Vec<&str> = deploy.hosts.iter().map(|h| h.name.as_str()).collect();
            return Err(ConfigError {
                file: "--host".into(),
                line: 0,
                column: 0,
                key: name.clone(),
                message: format!(
                    "no such host in {} (its hosts: {})",
                    path.display(),
                    names.join(", ")
                ),
            }
            .into());
        }
        Ok(Some(Self {
            path,
            deploy,
            name: name.clone(),
        }))
    }

    /// Whether this host runs the plant (it writes the run's summary).
    pub fn runs_plant(&self) -> bool {
        self.deploy.plant_host().name == self.name
    }
}
