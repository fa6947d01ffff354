//! Several localizers and a navsat transform wired as a configuration file
//! declares them: robot_localization's dual-EKF setup, replayable.

use super::FusionError;
use super::config::{FilterType, FusionConfig};
use super::localizer::{Estimate, Localizer, LocalizerConfig, SensorStats, map_to_odom};
use super::messages::{FixMsg, Message, is_absent};
use super::motion::Omnidirectional;
use super::navsat::NavsatTransform;
use super::reading::Backend;
use super::state::Body;
use estim_core::sigma_points::SigmaPoints;
use estim_core::{Ekf, Eskf, Predict, Ukf};
use nalgebra::Isometry3;

/// One localizer, on the back-end its configuration chose.
enum Node {
    Ekf(Box<Localizer<Ekf<Body<f64>>>>),
    Ukf(Box<Localizer<Ukf<Body<f64>>>>),
    Eskf(Box<Localizer<Eskf<Body<f64>>>>),
}

macro_rules! on_node {
    ($node:expr, $l:ident => $body:expr) => {
        match $node {
            Node::Ekf($l) => $body,
            Node::Ukf($l) => $body,
            Node::Eskf($l) => $body,
        }
    };
}

fn localizer<F: Backend + Predict<Omnidirectional> + Clone>(
    config: &LocalizerConfig,
    filter: F,
) -> Result<Box<Localizer<F>>, FusionError> {
    Ok(Box::new(Localizer::new(config.clone(), filter)?))
}

/// The localizers of a configuration, side by side, and its navsat
/// transform between them: robot_localization's `ekf_se_odom`,
/// `ekf_se_map` and `navsat_transform` nodes as one deterministic replay.
///
/// A message goes to every localizer with a sensor on its topic; an IMU
/// message on the navsat transform's IMU topic also gives it its heading.
/// A fix is converted at its own time with the estimate the transform
/// reads (its `odometry`: by default the localizer whose world frame is
/// `map`), brought to that time first, and goes on the transform's output
/// topic to the localizers that read it.
///
/// Cost: the localizers' own (one prediction and update per reading each),
/// plus a projection per fix.
pub struct System {
    names: Vec<String>,
    nodes: Vec<Node>,
    navsat: Option<(NavsatTransform, usize)>,
    fixes: Vec<(f64, FixMsg)>,
    /// Fixes the transform could not convert yet (no heading) or refused.
    pub fixes_unused: usize,
}

impl System {
    /// The system of a configuration, each localizer started at its
    /// `initial_state` and `initial_estimate_covariance`.
    ///
    /// # Errors
    ///
    /// [`FusionError::Config`] for parameters a localizer refuses, a
    /// navsat transform whose `odometry` names no localizer, or a
    /// configuration without localizers.
    pub fn new(config: &FusionConfig) -> Result<Self, FusionError> {
        if config.filters.is_empty() {
            return Err(FusionError::Config {
                key: String::new(),
                line: None,
                message: "no filter instance in the configuration".into(),
            });
        }
        let mut names = Vec::new();
        let mut nodes = Vec::new();
        for f in &config.filters {
            let c = &f.config;
            let bad = |e: estim_core::Error| FusionError::Config {
                key: format!("{}.initial_estimate_covariance", c.name),
                line: None,
                message: e.to_string(),
            };
            let x0 = c.initial_body();
            let p0 = c.initial_estimate_covariance;
            nodes.push(match f.filter_type {
                FilterType::Ekf => Node::Ekf(localizer(c, Ekf::new(x0, p0).map_err(bad)?)?),
                FilterType::Eskf => {
                    let mut filter = Eskf::new(x0, p0).map_err(bad)?;
                    for (i, _) in c.consider.iter().enumerate().filter(|(_, c)| **c) {
                        filter.freeze(i..i + 1);
                    }
                    Node::Eskf(localizer(c, filter)?)
                }
                FilterType::Ukf => {
                    let (alpha, beta, kappa) = f.sigma_points;
                    Node::Ukf(localizer(c, Ukf::new(x0, p0, SigmaPoints::merwe(alpha, beta, kappa)).map_err(bad)?)?)
                }
            });
            names.push(c.name.clone());
        }
        let navsat = match &config.navsat {
            None => None,
            Some(n) => {
                let i = match &n.odometry {
                    Some(name) => names.iter().position(|m| m == name).ok_or_else(|| FusionError::Config {
                        key: "navsat_transform.odometry".into(),
                        line: None,
                        message: format!("no filter instance `{name}`"),
                    })?,
                    None => config.filters.iter().position(|f| f.config.world_frame == "map").unwrap_or(0),
                };
                Some((NavsatTransform::new(n.clone()), i))
            }
        };
        Ok(Self { names, nodes, navsat, fixes: Vec::new(), fixes_unused: 0 })
    }

    /// The localizers' names, in configuration order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// The estimate of localizer `name` at the present.
    pub fn estimate(&self, name: &str) -> Option<Estimate> {
        on_node!(&self.nodes[self.index(name)?], l => l.estimate())
    }

    /// The parameters of localizer `name`.
    pub fn config(&self, name: &str) -> Option<&LocalizerConfig> {
        Some(on_node!(&self.nodes[self.index(name)?], l => l.config()))
    }

    /// The sensor counts of localizer `name`.
    pub fn stats(&self, name: &str) -> Vec<(String, SensorStats)> {
        self.index(name)
            .map(|i| on_node!(&self.nodes[i], l => l.stats().map(|(n, s)| (n.to_string(), s.clone())).collect()))
            .unwrap_or_default()
    }

    /// The navsat transform, if the configuration has one.
    pub fn navsat(&self) -> Option<&NavsatTransform> {
        self.navsat.as_ref().map(|(n, _)| n)
    }

    /// `map → odom`: from the localizer whose world frame is `map` and the
    /// one whose world frame is `odom`, once both have started.
    pub fn map_to_odom(&self) -> Option<Isometry3<f64>> {
        let by_frame = |frame: &str| {
            self.nodes
                .iter()
                .find(|n| on_node!(n, l => l.config().world_frame == frame))
                .and_then(|n| on_node!(n, l => l.estimate()))
        };
        Some(map_to_odom(&by_frame("map")?, &by_frame("odom")?))
    }

    /// Queues message `m` on `topic`, describing time `t` (a
    /// [`Message::Fix`] for the navsat transform, on its GPS topic).
    ///
    /// # Errors
    ///
    /// [`FusionError::UnknownTopic`] when nothing reads the topic;
    /// otherwise the localizers' [`Localizer::push`] errors (nothing is
    /// queued anywhere then).
    pub fn push(&mut self, topic: &str, t: f64, m: Message) -> Result<(), FusionError> {
        match m {
            Message::Fix(fix) => {
                let Some((n, _)) = &self.navsat else { return Err(FusionError::UnknownTopic(topic.into())) };
                if n.config().gps_topic != topic {
                    return Err(FusionError::UnknownTopic(topic.into()));
                }
                if !(t.is_finite() && fix.latitude.is_finite() && fix.longitude.is_finite() && fix.altitude.is_finite())
                {
                    return Err(FusionError::Message {
                        topic: topic.into(),
                        source: estim_core::Error::NonFinite { what: "fix" },
                    });
                }
                self.fixes.push((t, fix));
                Ok(())
            }
            m => {
                let readers: Vec<usize> =
                    (0..self.nodes.len()).filter(|&i| on_node!(&self.nodes[i], l => l.reads(topic))).collect();
                let heading = match (&self.navsat, &m) {
                    (Some((n, _)), Message::Imu(imu))
                        if n.config().imu_topic == topic && !is_absent(&imu.orientation_covariance) =>
                    {
                        Some(imu.orientation)
                    }
                    _ => None,
                };
                if readers.is_empty() && heading.is_none() {
                    return Err(FusionError::UnknownTopic(topic.into()));
                }
                // all or nothing: every reader checks before any queues
                let mut sensors = Vec::with_capacity(readers.len());
                for &i in &readers {
                    sensors.push(on_node!(&self.nodes[i], l => l.checked(topic, t, &m))?);
                }
                if let (Some(q), Some((n, _))) = (heading, self.navsat.as_mut()) {
                    // the heading in base_link: the mount of the IMU sensor on that topic
                    let mount = self
                        .nodes
                        .iter()
                        .find_map(|node| on_node!(node, l => l.config().sensor(topic).map(|s| s.mount)))
                        .unwrap_or_default();
                    n.imu(t, q * mount.inverse())
                        .map_err(|source| FusionError::Message { topic: topic.into(), source })?;
                }
                for (&i, &sensor) in readers.iter().zip(&sensors) {
                    on_node!(&mut self.nodes[i], l => l.enqueue(sensor, t, m.clone()));
                }
                Ok(())
            }
        }
    }

    /// Brings every localizer to time `t`: converts the queued fixes up to
    /// `t` in time order (each at its own time, with the estimate the
    /// transform reads), and fuses everything queued.
    ///
    /// # Errors
    ///
    /// [`FusionError::Filter`] for a time before a localizer's present or
    /// not finite (nothing changes); otherwise a localizer's
    /// [`Localizer::advance`] error or a converted fix it refuses.
    pub fn advance(&mut self, t: f64) -> Result<(), FusionError> {
        // refused before anything moves: every localizer must be able to go to t
        for node in &self.nodes {
            let now = on_node!(node, l => l.estimate().map_or(f64::NEG_INFINITY, |e| e.time));
            if !(t >= now && t.is_finite()) {
                return Err(FusionError::Filter {
                    what: "advance".into(),
                    source: estim_core::Error::InvalidTimeStep { dt: t - now },
                });
            }
        }
        self.fixes.sort_by(|a, b| a.0.total_cmp(&b.0));
        let due = self.fixes.iter().take_while(|(tf, _)| *tf <= t).count();
        let fixes: Vec<(f64, FixMsg)> = self.fixes.drain(..due).collect();
        let Self { nodes, navsat, fixes_unused, .. } = self;
        for (tf, fix) in fixes {
            let Some((navsat, source)) = navsat.as_mut() else { break };
            let source = *source;
            // the source brought to the fix's time, started or not (what
            // it has queued up to then may start it)
            let now = on_node!(&nodes[source], l => l.estimate().map(|e| e.time));
            if now.is_none_or(|now| now <= tf) {
                on_node!(&mut nodes[source], l => l.advance(tf))?;
            }
            let Some(robot) = on_node!(&nodes[source], l => l.estimate()) else {
                *fixes_unused += 1;
                continue;
            };
            let output = navsat.config().output_topic.clone();
            match navsat.convert(tf, &fix, &robot) {
                Ok(Some(odometry)) => {
                    for node in nodes.iter_mut() {
                        on_node!(node, l => if l.reads(&output) {
                            l.push(&output, tf, Message::Odometry(odometry.clone()))?;
                        });
                    }
                }
                Ok(None) | Err(_) => *fixes_unused += 1,
            }
        }
        for node in &mut self.nodes {
            on_node!(node, l => l.advance(t))?;
        }
        Ok(())
    }
}
