mod common;
use common::*;
use sac_eo::{ExpertWeighting, SacEo};

#[test]
#[ignore]
fn probe_curves() {
    let (experts, expert_return) = expert_trajectories(4, 7);
    let expert_eval = {
        let mut env = PointMass::new(99);
        let mut tot = 0.0;
        for _ in 0..5 {
            use sac_eo::env::Environment;
            let mut s = env.reset();
            loop { let st = env.step(&expert_action(&s)); tot += st.reward; s = st.observation; if st.truncated { break; } }
        }
        tot / 5.0
    };
    println!("expert return {expert_return} eval {expert_eval}");
    for mode in [ExpertWeighting::Sac, ExpertWeighting::Adaptive] {
        for seed in 0..3 {
            let mut cfg = small_config(seed);
            cfg.expert_weighting = mode;
            let mut agent = SacEo::new(cfg, 4, 2).unwrap();
            agent.set_expert_trajectories(&experts).unwrap();
            let mut env = PointMass::new(seed + 100);
            let t = std::time::Instant::now();
            let mut line = String::new();
            sac_eo::env::train(&mut agent, &mut env, 8000, |agent, s| {
                if s.env_steps % 500 == 0 {
                    let r = evaluation_return(agent);
                    line += &format!(" {}:{:.1}/{:.2}", s.env_steps, r, s.eps_k);
                }
                true
            }).unwrap();
            println!("{mode:?} seed {seed} ({:.1}s): {line}", t.elapsed().as_secs_f32());
        }
    }
}
