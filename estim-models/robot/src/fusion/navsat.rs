//! GPS fixes into the world frame: robot_localization's
//! `navsat_transform_node`, on the geo3d crate's geodesy.

use super::localizer::Estimate;
use super::messages::{FixMsg, OdometryMsg, PoseMsg, TwistMsg};
use super::state::euler;
use super::{FusionError, IGNORED_VARIANCE};
use estim_core::Error;
use geo3d::{Geodetic, LocalFrame, TransverseMercator, UtmUps};
use nalgebra::{Isometry3, Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A position on the UTM grid, with the grid's distortion there.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Utm {
    /// Zone, 1 to 60.
    pub zone: u8,
    /// Northern hemisphere (false: false northing 10,000 km).
    pub north: bool,
    /// Easting, metres (500 km on the central meridian).
    pub easting: f64,
    /// Northing, metres.
    pub northing: f64,
    /// Meridian convergence: the bearing of grid north clockwise from
    /// true north, degrees (GeographicLib's γ).
    pub convergence_deg: f64,
    /// The point scale factor.
    pub scale: f64,
}

fn geodetic(lat: f64, lon: f64, alt: f64) -> Result<Geodetic, Error> {
    if !(lat.is_finite() && lon.is_finite() && alt.is_finite()) {
        return Err(Error::NonFinite { what: "latitude, longitude or altitude" });
    }
    if lat.abs() > 90.0 {
        return Err(Error::InvalidParameter { what: "latitude", value: lat, expected: "within ±90°" });
    }
    Ok(Geodetic::new(lat, lon, alt))
}

/// The UTM zone of a position: the standard 6° zone with the Norway (32V)
/// and Svalbard (31X, 33X, 35X, 37X) exceptions.
///
/// # Errors
///
/// [`Error::NonFinite`], or [`Error::InvalidParameter`] beyond UTM's 80° S
/// to 84° N (the polar caps are UPS: use a local tangent plane there).
pub fn utm_zone(lat: f64, lon: f64) -> Result<u8, Error> {
    let g = geodetic(lat, lon, 0.0)?;
    match UtmUps::standard_zone(g) {
        Some(z) if z > 0 => Ok(z),
        _ => Err(Error::InvalidParameter {
            what: "latitude (UTM covers 80° S to 84° N)",
            value: lat,
            expected: "within UTM",
        }),
    }
}

/// A position's UTM coordinates in its standard zone ([`utm_zone`]) and
/// hemisphere. Karney's 6th-order Krüger series (through geo3d), accurate
/// to nanometres within a zone.
///
/// # Errors
///
/// As [`utm_zone`].
pub fn utm(lat: f64, lon: f64) -> Result<Utm, Error> {
    utm_in_zone(lat, lon, utm_zone(lat, lon)?, lat >= 0.0)
}

/// A position's coordinates in a chosen zone and hemisphere: how a
/// navsat transform keeps every fix in its datum's grid, so that crossing
/// a zone edge (or the equator) does not make the position jump by the
/// width of a zone (robot_localization's issue #222; its ROS 2 regression
/// fixed by PR #917). Accurate to a millimetre up to about 4° of longitude
/// beyond the zone's edge, and usable (metric, continuous) well past it.
///
/// # Errors
///
/// [`Error::NonFinite`]; [`Error::InvalidParameter`] for a zone outside 1
/// to 60, or a position more than 60° of longitude from the zone's centre.
pub fn utm_in_zone(lat: f64, lon: f64, zone: u8, north: bool) -> Result<Utm, Error> {
    let g = geodetic(lat, lon, 0.0)?;
    if !(1..=60).contains(&zone) {
        return Err(Error::InvalidParameter { what: "UTM zone", value: zone as f64, expected: "1 to 60" });
    }
    let lon0 = 6.0 * zone as f64 - 183.0;
    let dlon = (lon - lon0 + 540.0).rem_euclid(360.0) - 180.0;
    if dlon.abs() > 60.0 {
        return Err(Error::InvalidParameter {
            what: "longitude (too far from the zone)",
            value: lon,
            expected: "within 60° of the zone's centre",
        });
    }
    let p = TransverseMercator::UTM.forward(lon0, g);
    Ok(Utm {
        zone,
        north,
        easting: p.x_m + 500_000.0,
        northing: p.y_m + if north { 0.0 } else { 10_000_000.0 },
        convergence_deg: p.convergence_deg,
        scale: p.scale,
    })
}

/// East, north, up of a position from a datum (latitude, longitude in
/// degrees, ellipsoidal height in metres), on WGS84, through ECEF (geo3d).
///
/// # Errors
///
/// [`Error::NonFinite`] or [`Error::InvalidParameter`] for a position that
/// is not one.
pub fn enu(datum: (f64, f64, f64), lat: f64, lon: f64, alt: f64) -> Result<Vector3<f64>, Error> {
    let frame = LocalFrame::new(geodetic(datum.0, datum.1, datum.2)?);
    let e = frame.enu_of(geodetic(lat, lon, alt)?);
    Ok(Vector3::new(e.east, e.north, e.up))
}

/// A navsat transform's parameters (robot_localization's names).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NavsatConfig {
    /// Output rate, Hz (robot_localization's; fixes are converted as they
    /// come here).
    pub frequency: f64,
    /// Seconds to wait before computing the transform.
    pub delay: f64,
    /// Added to the IMU's yaw, radians (east of true north positive).
    pub magnetic_declination_radians: f64,
    /// Added to the IMU's yaw, radians (so that it reads 0 facing east).
    pub yaw_offset: f64,
    /// Put every converted fix at z = 0.
    pub zero_altitude: bool,
    /// Take the heading from the filter's output instead of an IMU.
    pub use_odometry_yaw: bool,
    /// A local tangent plane (ENU at the first fix or datum) instead of UTM.
    pub use_local_cartesian: bool,
    /// A given datum (latitude°, longitude°, yaw rad ENU) instead of the
    /// first fix (robot_localization's `wait_for_datum` with `datum`).
    pub datum: Option<(f64, f64, f64)>,
    /// The topic of the fixes (estim).
    pub gps_topic: String,
    /// The topic of the IMU whose yaw gives the heading (estim).
    pub imu_topic: String,
    /// The filter whose output it reads (estim; default the one whose
    /// `world_frame` is `map`).
    pub odometry: Option<String>,
    /// The topic it writes the converted fixes on (estim).
    pub output_topic: String,
    /// The GPS antenna's position in `base_link`, metres (estim;
    /// robot_localization reads it from tf).
    pub antenna_offset: Vector3<f64>,
}

impl Default for NavsatConfig {
    fn default() -> Self {
        Self {
            frequency: 10.0,
            delay: 0.0,
            magnetic_declination_radians: 0.0,
            yaw_offset: 0.0,
            zero_altitude: false,
            use_odometry_yaw: false,
            use_local_cartesian: false,
            datum: None,
            gps_topic: "gps/fix".into(),
            imu_topic: "imu/data".into(),
            odometry: None,
            output_topic: "odometry/gps".into(),
            antenna_offset: Vector3::zeros(),
        }
    }
}

/// Where fixes are expressed before the world frame: a UTM zone (fixed at
/// the datum's), or a tangent plane.
#[derive(Clone, Debug)]
enum Cartesian {
    Utm { zone: u8, north: bool },
    Local(LocalFrame),
}

impl Cartesian {
    fn at(c: &NavsatConfig, lat: f64, lon: f64) -> Result<Self, Error> {
        Ok(if c.use_local_cartesian {
            Cartesian::Local(LocalFrame::new(geodetic(lat, lon, 0.0)?))
        } else {
            Cartesian::Utm { zone: utm_zone(lat, lon)?, north: lat >= 0.0 }
        })
    }

    /// The position and the meridian convergence (radians; 0 on a tangent
    /// plane, whose y axis is true north).
    fn position(&self, lat: f64, lon: f64, alt: f64) -> Result<(Vector3<f64>, f64), Error> {
        match self {
            Cartesian::Utm { zone, north } => {
                let u = utm_in_zone(lat, lon, *zone, *north)?;
                Ok((Vector3::new(u.easting, u.northing, alt), u.convergence_deg.to_radians()))
            }
            Cartesian::Local(frame) => {
                let e = frame.enu_of(geodetic(lat, lon, alt)?);
                Ok((Vector3::new(e.east, e.north, e.up), 0.0))
            }
        }
    }
}

/// robot_localization's navsat transform: the first fix (or the datum),
/// the filter's pose at that time and the heading (IMU yaw + magnetic
/// declination + yaw offset + meridian convergence) fix the transform
/// from UTM (or a tangent plane) to the world frame; every fix after it
/// becomes a pose in the world frame (the antenna's offset removed with
/// the robot's present orientation, the covariance rotated), to fuse as
/// odometry. The zone and hemisphere stay those of the first fix.
///
/// Cost: one transverse Mercator projection per fix (a few hundred flops).
#[derive(Clone, Debug)]
pub struct NavsatTransform {
    config: NavsatConfig,
    /// IMU orientations `(t, q)` in time order, until the transform is
    /// computed (then cleared).
    imu_orientations: std::collections::VecDeque<(f64, UnitQuaternion<f64>)>,
    first_time: Option<f64>,
    cartesian: Option<Cartesian>,
    world_from_cartesian: Option<Isometry3<f64>>,
}

impl NavsatTransform {
    /// A transform with parameters `config`, not yet computed.
    pub fn new(config: NavsatConfig) -> Self {
        Self {
            config,
            imu_orientations: std::collections::VecDeque::new(),
            first_time: None,
            cartesian: None,
            world_from_cartesian: None,
        }
    }

    /// The parameters.
    pub fn config(&self) -> &NavsatConfig {
        &self.config
    }

    /// The transform from the cartesian frame (UTM or tangent plane) to the
    /// world frame, once computed.
    pub fn world_from_cartesian(&self) -> Option<&Isometry3<f64>> {
        self.world_from_cartesian.as_ref()
    }

    /// Takes the IMU's orientation in the world (ENU, the mount removed) at
    /// time `t`. The transform uses the latest taken at or before its fix's
    /// time; they are kept until it is computed.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a time or an orientation that is not finite
    /// (a bad sample is refused, not taken as the heading).
    pub fn imu(&mut self, t: f64, orientation: UnitQuaternion<f64>) -> Result<(), Error> {
        if !(t.is_finite() && orientation.coords.iter().all(|v| v.is_finite())) {
            return Err(Error::NonFinite { what: "IMU orientation or time" });
        }
        if self.world_from_cartesian.is_some() {
            return Ok(());
        }
        let at = self.imu_orientations.partition_point(|(tq, _)| *tq <= t);
        self.imu_orientations.insert(at, (t, orientation));
        // until the transform is computed: a replay may push minutes of
        // samples before its first fix is converted (at most 2¹⁶ kept, the
        // oldest dropped: 22 minutes at 50 Hz)
        if self.imu_orientations.len() > 1 << 16 {
            self.imu_orientations.pop_front();
        }
        Ok(())
    }

    /// The heading in the cartesian frame at time `t`: yaw (ENU, 0 east) +
    /// declination + offset + convergence, and the orientation's roll and
    /// pitch.
    fn heading(&self, t: f64, robot: &Estimate, convergence: f64) -> Option<UnitQuaternion<f64>> {
        let q = if self.config.use_odometry_yaw {
            robot.state.orientation
        } else {
            self.imu_orientations.iter().rev().find(|(tq, _)| *tq <= t)?.1
        };
        let [roll, pitch, yaw] = euler(&q);
        let yaw = yaw + self.config.magnetic_declination_radians + self.config.yaw_offset + convergence;
        Some(UnitQuaternion::from_euler_angles(roll, pitch, yaw))
    }

    /// Converts fix `fix` at time `t` with the world-frame filter's
    /// estimate `robot` at that time. `Ok(None)` until the transform can be
    /// computed (no heading yet, or within `delay` of the first fix).
    ///
    /// # Errors
    ///
    /// [`FusionError::Message`] for a fix that is not finite, outside UTM
    /// (use `use_local_cartesian` there) or too far from the datum's zone,
    /// or whose covariance is not finite; nothing changes then.
    pub fn convert(&mut self, t: f64, fix: &FixMsg, robot: &Estimate) -> Result<Option<OdometryMsg>, FusionError> {
        let bad = |source| FusionError::Message { topic: self.config.gps_topic.clone(), source };
        if !fix.covariance.iter().all(|v| v.is_finite()) {
            return Err(bad(Error::NonFinite { what: "fix covariance" }));
        }
        if self.world_from_cartesian.is_none() {
            // the delay runs from the first fix that is a position
            Cartesian::at(&self.config, fix.latitude, fix.longitude).map_err(bad)?;
            let first = *self.first_time.get_or_insert(t);
            if t - first < self.config.delay {
                return Ok(None);
            }
            let (cartesian, origin) = match self.config.datum {
                Some((lat, lon, _)) => (Cartesian::at(&self.config, lat, lon).map_err(bad)?, (lat, lon, 0.0)),
                None => (
                    Cartesian::at(&self.config, fix.latitude, fix.longitude).map_err(bad)?,
                    (fix.latitude, fix.longitude, fix.altitude),
                ),
            };
            let (p, convergence) = cartesian.position(origin.0, origin.1, origin.2).map_err(bad)?;
            let (robot_in_cartesian, world_pose) = match self.config.datum {
                Some((_, _, yaw)) => {
                    let heading = yaw + self.config.magnetic_declination_radians + self.config.yaw_offset + convergence;
                    let q = UnitQuaternion::from_euler_angles(0.0, 0.0, heading);
                    (Isometry3::from_parts(Translation3::from(p), q), Isometry3::identity())
                }
                None => {
                    let Some(heading) = self.heading(t, robot, convergence) else { return Ok(None) };
                    // the robot's origin, the antenna's offset taken off
                    // with the full orientation; then the heading alone
                    let origin = p - heading * self.config.antenna_offset;
                    let yaw = UnitQuaternion::from_euler_angles(0.0, 0.0, euler(&heading)[2]);
                    let robot_yaw = UnitQuaternion::from_euler_angles(0.0, 0.0, euler(&robot.state.orientation)[2]);
                    (
                        Isometry3::from_parts(Translation3::from(origin), yaw),
                        Isometry3::from_parts(Translation3::from(robot.state.position), robot_yaw),
                    )
                }
            };
            self.world_from_cartesian = Some(world_pose * robot_in_cartesian.inverse());
            self.imu_orientations.clear();
            self.cartesian = Some(cartesian);
        }
        let (Some(cartesian), Some(transform)) = (&self.cartesian, &self.world_from_cartesian) else { return Ok(None) };
        let (p, _) = cartesian.position(fix.latitude, fix.longitude, fix.altitude).map_err(bad)?;
        let mut position = transform * nalgebra::Point3::from(p) - robot.state.orientation * self.config.antenna_offset;
        if self.config.zero_altitude {
            position.z = 0.0;
        }
        let r: Matrix3<f64> = transform.rotation.to_rotation_matrix().into_inner();
        let mut covariance = Matrix6::zeros();
        covariance.fixed_view_mut::<3, 3>(0, 0).copy_from(&(r * fix.covariance * r.transpose()));
        for i in 3..6 {
            covariance[(i, i)] = IGNORED_VARIANCE;
        }
        let mut twist = Matrix6::zeros();
        for i in 0..6 {
            twist[(i, i)] = IGNORED_VARIANCE;
        }
        Ok(Some(OdometryMsg {
            pose: PoseMsg { position: position.coords, orientation: UnitQuaternion::identity(), covariance },
            twist: TwistMsg { linear: Vector3::zeros(), angular: Vector3::zeros(), covariance: twist },
        }))
    }
}
