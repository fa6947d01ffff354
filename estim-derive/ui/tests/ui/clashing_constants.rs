use estim_derive::State;

#[derive(State, Clone, Debug)]
#[allow(non_snake_case)]
struct Pose<T> {
    gyro_bias: T,
    gyroBias: T,
}

fn main() {}
