use estim_derive::State;

#[derive(State, Clone, Debug)]
struct Pose<T> {
    #[angle(degrees)]
    a: T,
    #[angle = "wrap"]
    b: T,
    #[angle]
    #[angle]
    c: T,
}

fn main() {}
