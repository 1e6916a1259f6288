use wildhand_fit::synthetic::{CaseOptions, case};
use wildhand_fit::{FitOptions, Fitter};
use wildhand_model::rng::SplitMix64;
use wildhand_model::rotation::rodrigues;
use wildhand_model::{HandModel, PoseConfig, builtin};
fn main() {
    let m = HandModel::<f64>::new(builtin::builtin_right().clone()).unwrap();
    let args: Vec<usize> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let (hyp, probe, noise) = (args[0], args[1], args[2] as f64);
    let f = Fitter::new(&m, FitOptions { hypotheses: hyp, probe_iterations: probe, ..Default::default() }).unwrap();
    let mut rng = SplitMix64::new(11);
    let opt = CaseOptions { noise_px: noise, drop: if noise > 0.0 { 0.1 } else { 0.0 }, ..Default::default() };
    let (mut e2, mut e3, mut basin, mut below) = (0.0, 0.0, 0, 0);
    let n = 100;
    let t = std::time::Instant::now();
    for _ in 0..n {
        let c = case(&m, &PoseConfig::default(), &opt, &mut rng);
        let r = f.fit(&c.observation).unwrap();
        let err2 = r.joints2d.iter().zip(&c.truth2d).map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()).sum::<f64>() / 21.0;
        let rel = |v: &[[f64; 3]]| v.iter().map(|p| [p[0] - v[0][0], p[1] - v[0][1], p[2] - v[0][2]]).collect::<Vec<_>>();
        let (a, b) = (rel(&r.joints3d), rel(&c.truth3d));
        let err3 = a.iter().zip(&b).map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()).sum::<f64>() / 20.0 * 1000.0;
        let (ra, rb) = (rodrigues(&r.camera.rot), rodrigues(&c.camera.rot));
        let tr: f64 = (0..3).map(|i| (0..3).map(|k| ra[k * 3 + i] * rb[k * 3 + i]).sum::<f64>()).sum();
        let ang = ((tr - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees();
        if ang < 30.0 { basin += 1; }
        let truth = f.objective_at(&c.observation, &c.camera, &c.betas, &c.pose);
        if r.objective <= truth * 1.001 { below += 1; }
        e2 += err2 / n as f64;
        e3 += err3 / n as f64;
    }
    println!("hyp {hyp} probe {probe} noise {noise}: 2D {e2:.2} px, 3D {e3:.1} mm, basin {basin}%, obj<=truth {below}%, {:.1} ms/fit", t.elapsed().as_secs_f64() * 1000.0 / n as f64);
}
