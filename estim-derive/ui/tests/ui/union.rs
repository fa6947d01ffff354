use estim_derive::State;

#[derive(State)]
union Bits<T: Copy> {
    a: T,
    b: u64,
}

fn main() {}
