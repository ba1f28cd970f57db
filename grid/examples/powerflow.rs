//! Run one AC power flow on a Grid2Op environment folder and print the most loaded lines.
//!
//!     cargo run --release -p grid --example powerflow -- data/l2rpn_wcci_2020 [--dc]
//!
//! Injections are those of grid.json unless the first chronic's first row is there.

use std::sync::Arc;

use grid::{Injections, Network, PowerFlow};

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(dir) = args.next() else {
        eprintln!("usage: powerflow <env folder> [--dc]");
        std::process::exit(2);
    };
    let dc = args.any(|a| a == "--dc");
    let net = match Network::from_env_dir(&dir) {
        Ok(n) => Arc::new(n),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    let inj = Injections::from_network(&net);
    let topo = net.initial_topo_vect();
    let mut pf = PowerFlow::new(net.clone());
    let t0 = std::time::Instant::now();
    let res = if dc { pf.dc(&topo, &inj) } else { pf.ac(&topo, &inj) };
    let elapsed = t0.elapsed();
    match res {
        Ok(r) => {
            let rho = r.rho(&net.thermal_limit_a);
            let mut order: Vec<usize> = (0..rho.len()).collect();
            order.sort_by(|a, b| rho[*b].total_cmp(&rho[*a]));
            println!(
                "{}: {} substations, {} lines, {} gens, {} loads; {} power flow converged in {} iteration(s), {:.0} µs",
                net.name,
                net.n_sub(),
                net.n_line(),
                net.n_gen(),
                net.n_load(),
                if dc { "DC" } else { "AC" },
                r.iterations,
                elapsed.as_secs_f64() * 1e6
            );
            println!("max rho = {:.4} on line {} ({})", rho[order[0]], order[0], net.lines[order[0]].name);
            println!("losses = {:.3} MW", r.losses_mw());
            for &l in order.iter().take(5) {
                println!(
                    "  line {:>3} {:<12} rho {:.4}  p_or {:>9.3} MW  a_or {:>8.2} A",
                    l, net.lines[l].name, rho[l], r.flows.p_or[l], r.flows.a_or[l]
                );
            }
        }
        Err(e) => {
            eprintln!("power flow failed: {e}");
            std::process::exit(1);
        }
    }
}
