//! A swarm for flights on this machine: this host's engine the manager and the ground node,
//! and either a second engine in a network namespace ([`crate::worker`]) as the vehicle node
//! or this one node carrying both roles. Dropped: the swarm left, the worker stopped.

use crate::docker::{Docker, Swarm};
use crate::worker::{Worker, WorkerOptions};
use crate::{Role, SwarmError};

/// The engines and the swarm they form.
#[derive(Debug)]
pub struct Cluster {
    // Fields drop in order: the swarm is left before the worker stops.
    /// The swarm, this host's engine its manager.
    pub swarm: Swarm,
    /// The vehicle node's engine, if it is not this host's.
    pub worker: Option<Worker>,
    /// Node id of the ground node.
    pub ground: String,
    /// Node id of the vehicle node.
    pub vehicle: String,
}

impl Cluster {
    /// Two engines: this one (ground) and a worker (vehicle) holding `image`, copied in.
    pub fn two_engines(image: &str) -> Result<Cluster, SwarmError> {
        let local = Docker::local();
        let worker = Worker::start(&WorkerOptions::default(), &local)?;
        let addr = worker.options.host_addr.clone();
        let mut swarm = Swarm::init(local.clone(), &addr)?;
        swarm.join(worker.docker.clone(), &worker.options.worker_addr, &addr)?;
        worker.load_image(&local, image)?;
        let (ground, vehicle) = (local.node_id()?, worker.docker.node_id()?);
        swarm.label(&ground, &[Role::Ground])?;
        swarm.label(&vehicle, &[Role::Vehicle])?;
        Ok(Cluster {
            swarm,
            worker: Some(worker),
            ground,
            vehicle,
        })
    }

    /// One engine, its node both vehicle and ground.
    pub fn one_engine() -> Result<Cluster, SwarmError> {
        let local = Docker::local();
        let swarm = Swarm::init(local.clone(), "127.0.0.1")?;
        let node = local.node_id()?;
        swarm.label(&node, &[Role::Vehicle, Role::Ground])?;
        Ok(Cluster {
            swarm,
            worker: None,
            ground: node.clone(),
            vehicle: node,
        })
    }

    /// The engine that runs the vehicle's services.
    pub fn vehicle_engine(&self) -> &Docker {
        self.worker
            .as_ref()
            .map_or(&self.swarm.manager, |w| &w.docker)
    }

    /// The id of the running container of `service` (`<stack>_<name>`) on `engine`.
    pub fn container(engine: &Docker, service: &str) -> Result<String, SwarmError> {
        let filter = format!("label=com.docker.swarm.service.name={service}");
        let id = engine.run(&["ps", "-q", "--filter", &filter])?;
        let id = id.lines().next().unwrap_or("").trim().to_string();
        match id.is_empty() {
            false => Ok(id),
            true => Err(SwarmError::Docker {
                command: format!("docker ps --filter {filter}"),
                output: "no running container".into(),
            }),
        }
    }
}
