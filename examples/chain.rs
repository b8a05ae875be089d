//! The generator-scaling benchmark's mechanism: a rotating cantilever of n
//! rigid segments with torsion springs between them (the classic
//! centrifugal-stiffening problem), as a model file on standard output:
//! a hub offset 0.1 m from the vertical spin axis, segments of length
//! h = 1/n and mass 2/n, springs k_t = 50 n, gravity along the axis; the
//! same chain as ../shared/peers/chain_scaling.py counts in CasADi and SymPy.
//!
//! `cargo run --release --example chain -- 16 > /tmp/chain_16.yaml`
//! (keep the file out of models/: it is a benchmark, not a built-in model).

fn main() {
    let n: usize = match std::env::args().nth(1).map(|a| a.parse()) {
        Some(Ok(n)) if (1..=10_000).contains(&n) => n,
        _ => {
            eprintln!("usage: chain N   (N segments, 1 to 10000)");
            std::process::exit(2);
        }
    };
    print!("{}", chain(n));
}

/// The model file of an n-segment chain.
pub fn chain(n: usize) -> String {
    let mut y = format!(
        "# A rotating cantilever of {n} segments (examples/chain.rs).\ngravity: [0, 0, \"-g\"]\nparameters:\n  h: {}\n  ms: {}\n  kt: {}\n  g: 9.81\nbodies:\n  hub: {{ mass: 1.0 }}\n",
        1.0 / n as f64,
        2.0 / n as f64,
        50.0 * n as f64
    );
    for i in 0..n {
        y.push_str(&format!(
            "  s{i}: {{ mass: ms, com: [0, 0, \"-h/2\"], inertia: [\"ms*h^2/12\", \"ms*h^2/12\", 0] }}\n"
        ));
    }
    y.push_str(
        "joints:\n  - { name: spin, type: revolute, parent: ground, child: hub, axis: [0, 0, 1], driven: true }\n",
    );
    for i in 0..n {
        let (parent, at) =
            if i == 0 { ("hub".to_string(), "[0.1, 0, 0]") } else { (format!("s{}", i - 1), "[0, 0, \"-h\"]") };
        y.push_str(&format!(
            "  - {{ name: q{i}, type: revolute, parent: {parent}, child: s{i}, at: {at}, axis: [0, 1, 0], initial: 0.1 }}\n"
        ));
    }
    y.push_str("forces:\n");
    for i in 0..n {
        y.push_str(&format!("  - {{ type: torsion_spring, joint: q{i}, stiffness: kt }}\n"));
    }
    y
}
