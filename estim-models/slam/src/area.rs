//! Local areas for planar SLAM: when to enter a new area of the compressed
//! filter, and which landmarks it holds.

use crate::map::Slam;
use crate::sensor::Point;
use estim_core::Error;
use estim_robot::Pose;

/// Guivant and Nebot's local areas for a robot whose sensor sees `range`
/// metres: an area holds every landmark within `2.5 range` of where the
/// robot was when it was entered, and is left once the robot is more than
/// `range` from there. Every landmark within the sensor's range is then in
/// the area, with `range / 2` to spare for the estimates' error.
///
/// Each change of area costs one full-map step ([`Slam::leave_area`],
/// `O(n² n₀)`); the readings in between cost the area's size only. Larger
/// areas are left less often but cost more per reading and per leaving;
/// on the simulator with 1000 landmarks, leaving after `range` was the
/// fastest of `range / 4` to `4 range` (`docs/performance.md`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalAreas {
    range: f64,
    centre: Option<Point>,
}

impl LocalAreas {
    /// Areas for a sensor of range `range` (metres).
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] unless `range` is finite and positive.
    pub fn new(range: f64) -> Result<Self, Error> {
        if !(range > 0.0 && range.is_finite()) {
            return Err(Error::InvalidParameter {
                what: "sensor range of the local areas",
                value: range,
                expected: "finite and positive",
            });
        }
        Ok(Self { range, centre: None })
    }

    /// The sensor range the areas are built for.
    pub fn range(&self) -> f64 {
        self.range
    }

    /// Enters a new area if the robot has left the current one (or the
    /// SLAM is in none, having left it for a removal or a reading outside
    /// it). Returns whether it did. Call it before each scan.
    ///
    /// # Errors
    ///
    /// Those of [`Slam::leave_area`] and [`Slam::enter_area`].
    pub fn follow(&mut self, slam: &mut Slam<Pose<f64>, Point>) -> Result<bool, Error> {
        let at = Point::new(slam.robot().x, slam.robot().y);
        let inside = self.centre.is_some_and(|c| (at - c).norm() <= self.range);
        if slam.in_area() && inside {
            return Ok(false);
        }
        slam.leave_area()?;
        let ids: Vec<u64> =
            slam.landmarks().filter(|(_, b, _)| (*b - at).norm() <= 2.5 * self.range).map(|(id, _, _)| id).collect();
        slam.enter_area(&ids)?;
        self.centre = Some(at);
        Ok(true)
    }
}
