use estim_derive::State;
use nalgebra::{UnitQuaternion, Vector2};

#[derive(State, Clone, Debug)]
struct Pose<T> {
    #[angle]
    p: Vector2<T>,
    #[angle]
    q: UnitQuaternion<T>,
}

fn main() {}
