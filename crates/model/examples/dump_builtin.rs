//! Writes the built-in hand's template and a few posed hands as OBJ files, and prints its
//! vital statistics: `cargo run -p wildhand-model --example dump_builtin -- OUT_DIR`.
use wildhand_model::mesh_io::Mesh;
use wildhand_model::{HandModel, Params, PoseConfig, builtin};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args().nth(1).unwrap_or_else(|| "out".into());
    std::fs::create_dir_all(&out)?;
    let data = builtin::builtin_right().clone();
    println!("vertices {} faces {}", data.num_vertices(), data.faces.len());
    let model = HandModel::<f64>::new(data.clone())?;
    let cfg = PoseConfig { flat_hand_mean: true, ..Default::default() };
    let poses: [[f64; 10]; 5] = [
        [0.0; 10],
        [2.0, 0., 0., 0., 0., 0., 0., 0., 0., 0.],
        [-2.0, 0., 0., 0., 0., 0., 0., 0., 0., 0.],
        [0.0, 2.0, 0., 0., 0., 0., 0., 0., 0., 0.],
        [1.0, -1.0, 1.0, -1.0, 1.0, 0., 0., 0., 0., 0.],
    ];
    for (k, p) in poses.iter().enumerate() {
        let o = model.forward(&cfg, &Params { betas: &[0.0; 10], pose: p, global_orient: &[0.0; 3] })?;
        let kp = &o.keypoints;
        println!("pose {k}: middle tip {:?}", &kp[36..39]);
        Mesh::from_flat(&o.vertices, &data.faces, &o.keypoints).write(&format!("{out}/pose{k}.obj").as_ref())?;
    }
    let j = data.rest_joints();
    for (i, p) in j.iter().enumerate() {
        println!("joint {i}: {:.4} {:.4} {:.4}", p[0], p[1], p[2]);
    }
    let v = &data.v_template;
    let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
    for c in v.chunks(3) {
        for k in 0..3 {
            lo[k] = lo[k].min(c[k]);
            hi[k] = hi[k].max(c[k]);
        }
    }
    println!("bbox {lo:?} {hi:?}");
    Ok(())
}
